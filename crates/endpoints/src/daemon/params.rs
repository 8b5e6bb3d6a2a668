//! The daemon's configuration as MAVLink parameters of its own component (191), read-only
//! (pure): a ground station's parameter screen (MAVProxy `param show`, QGroundControl,
//! Mission Planner) shows what the daemon runs with. PARAM_REQUEST_LIST / READ addressed to
//! our system and component (or component 0, all components) are answered from
//! [`ParamTable`] ([`crate::vehicle::params`], the same protocol code as the vehicle's);
//! PARAM_SET is refused by re-sending the current value (the file is the configuration).
//!
//! | name | value |
//! |---|---|
//! | `WS_MODE` | 0 advisory, 1 command |
//! | `WS_CMD_OUT` | 0 SET_ATTITUDE_TARGET, 1 RC_CHANNELS_OVERRIDE |
//! | `WS_CONTROLLER` | 0 recovery procedure, 1 ONNX policy, 2 another controller spec (a guidance law, …) |
//! | `WS_SYSID`, `WS_COMPID` | our ids |
//! | `WS_TGT_SYSID`, `WS_TGT_COMPID` | the autopilot's |
//! | `WS_STREAM_HZ` | the input stream rate asked for, Hz (0: not asked) |
//! | `WS_STALE_S`, `WS_WIND_STALE_S` | staleness limits, s |
//! | `WS_DET_VDOT` | energy trigger: airspeed rate below, m/s² |
//! | `WS_DET_H_M` | energy trigger below this height, m |
//! | `WS_DET_ARM_M` | detector armed below, m |
//! | `WS_F_MEAN`, `WS_F_INST` | F-factor triggers (1-km mean, instantaneous) |
//! | `WS_F_WARN`, `WS_F_SEVERE` | F-factor advisory levels |
//! | `WS_ADV_HZ`, `WS_ADV_REPEAT_S` | NAMED_VALUE_FLOAT rate, Hz; STATUSTEXT repeat, s |

use super::config::{CommandOutput, Config, ControllerSpec, Mode};
use crate::vehicle::params::ParamTable;
use shearguard_link::MavMessage;
use shearguard_link::dialect::MavParamType;

/// The daemon's read-only parameters.
#[derive(Debug, Clone)]
pub struct DaemonParams {
    /// The table.
    pub table: ParamTable,
    system: u8,
    component: u8,
}

impl DaemonParams {
    /// The parameters of `cfg` (see the module docs).
    pub fn new(cfg: &Config) -> Self {
        use MavParamType::{MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_REAL32};
        let d = &cfg.detector;
        let int = |v: bool| f64::from(u8::from(v));
        let values: [(&str, MavParamType, f64); 20] = [
            (
                "WS_MODE",
                MAV_PARAM_TYPE_INT16,
                int(cfg.mode == Mode::Command),
            ),
            (
                "WS_CMD_OUT",
                MAV_PARAM_TYPE_INT16,
                int(matches!(cfg.command, CommandOutput::RcOverride(_))),
            ),
            (
                "WS_CONTROLLER",
                MAV_PARAM_TYPE_INT16,
                match cfg.controller {
                    ControllerSpec::Procedure => 0.0,
                    ControllerSpec::Onnx(_) => 1.0,
                    ControllerSpec::Spec(_) => 2.0,
                },
            ),
            ("WS_SYSID", MAV_PARAM_TYPE_INT16, f64::from(cfg.system_id)),
            (
                "WS_COMPID",
                MAV_PARAM_TYPE_INT16,
                f64::from(cfg.component_id),
            ),
            (
                "WS_TGT_SYSID",
                MAV_PARAM_TYPE_INT16,
                f64::from(cfg.target_system),
            ),
            (
                "WS_TGT_COMPID",
                MAV_PARAM_TYPE_INT16,
                f64::from(cfg.target_component),
            ),
            (
                "WS_STREAM_HZ",
                MAV_PARAM_TYPE_REAL32,
                cfg.stream_rate_hz.unwrap_or(0.0),
            ),
            ("WS_STALE_S", MAV_PARAM_TYPE_REAL32, cfg.staleness_s),
            (
                "WS_WIND_STALE_S",
                MAV_PARAM_TYPE_REAL32,
                cfg.wind_staleness_s,
            ),
            (
                "WS_DET_VDOT",
                MAV_PARAM_TYPE_REAL32,
                d.airspeed_rate_below_mps2,
            ),
            (
                "WS_DET_H_M",
                MAV_PARAM_TYPE_REAL32,
                d.energy_trigger_height_below_m,
            ),
            ("WS_DET_ARM_M", MAV_PARAM_TYPE_REAL32, d.armed_below_m),
            ("WS_F_MEAN", MAV_PARAM_TYPE_REAL32, d.f_mean_at_least),
            ("WS_F_INST", MAV_PARAM_TYPE_REAL32, d.f_instant_at_least),
            ("WS_F_WARN", MAV_PARAM_TYPE_REAL32, cfg.f_factor.warning),
            ("WS_F_SEVERE", MAV_PARAM_TYPE_REAL32, cfg.f_factor.severe),
            ("WS_ADV_HZ", MAV_PARAM_TYPE_REAL32, cfg.advisory_rate_hz),
            (
                "WS_ADV_REPEAT_S",
                MAV_PARAM_TYPE_REAL32,
                cfg.advisory_repeat_s,
            ),
            (
                "WS_SHAKER_RAD",
                MAV_PARAM_TYPE_REAL32,
                cfg.stick_shaker_alpha_rad,
            ),
        ];
        let mut table = ParamTable::new();
        for (name, kind, v) in values {
            // Names and values are fixed above and in range: an error would be a bug here.
            table
                .add(name, kind, v as f32, true, None)
                .expect("a valid parameter");
        }
        Self {
            table,
            system: cfg.system_id,
            component: cfg.component_id,
        }
    }

    fn for_us(&self, sys: u8, comp: u8) -> bool {
        sys == self.system && (comp == self.component || comp == 0)
    }

    /// The PARAM_VALUEs that answer `msg` (none if it is not a parameter request for us).
    pub fn answer(&mut self, msg: &MavMessage) -> Vec<MavMessage> {
        let ours = match msg {
            MavMessage::PARAM_REQUEST_LIST(r) => self.for_us(r.target_system, r.target_component),
            MavMessage::PARAM_REQUEST_READ(r) => self.for_us(r.target_system, r.target_component),
            MavMessage::PARAM_SET(r) => self.for_us(r.target_system, r.target_component),
            _ => false,
        };
        if !ours {
            return Vec::new();
        }
        self.table
            .handle(msg)
            .map(|(out, _)| out)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::params::{param_id, param_name};
    use shearguard_link::dialect::{PARAM_REQUEST_LIST_DATA, PARAM_SET_DATA};

    fn cfg() -> Config {
        Config::from_toml(
            "[link]\naddress = \"udpout:127.0.0.1:14550\"\n[guidance]\nmode = \"command\"\n",
            std::path::Path::new("t.toml"),
        )
        .unwrap()
    }

    #[test]
    fn the_configuration_is_listed_and_cannot_be_set() {
        let c = cfg();
        let mut p = DaemonParams::new(&c);
        let list = |sys, comp| {
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: sys,
                target_component: comp,
            })
        };
        let all = p.answer(&list(1, 191));
        assert_eq!(all.len(), 20);
        for (i, m) in all.iter().enumerate() {
            let MavMessage::PARAM_VALUE(v) = m else {
                panic!()
            };
            assert_eq!((v.param_index as usize, v.param_count), (i, 20));
        }
        let MavMessage::PARAM_VALUE(v) = &all[0] else {
            panic!()
        };
        assert_eq!(
            (param_name(&v.param_id).as_str(), v.param_value),
            ("WS_MODE", 1.0)
        );
        assert_eq!(
            p.answer(&list(1, 0)).len(),
            20,
            "component 0: every component"
        );
        assert!(
            p.answer(&list(1, 1)).is_empty(),
            "the autopilot's, not ours"
        );
        assert!(p.answer(&list(2, 191)).is_empty());
        // A set is refused: the current value comes back.
        let set = MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: 99.0,
            target_system: 1,
            target_component: 191,
            param_id: param_id("WS_STALE_S").into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        let r = p.answer(&set);
        let MavMessage::PARAM_VALUE(v) = &r[0] else {
            panic!()
        };
        assert_eq!(f64::from(v.param_value), f64::from(c.staleness_s as f32));
    }
}
