//! Unit tests of the per-tick decision.

use super::*;
use crate::daemon::advisory::statustext_of;
use nalgebra::Vector3;
use shearguard_core::frames::Euler;
use shearguard_link::GeoOrigin;
use shearguard_link::convert::{AirData, AoaSsa, Attitude, GlobalPosition, WindEstimate};
use std::path::Path;

/// With `rc-override`, every RC convention stated (`source = "config"`, 1000/1500/2000).
fn config(mode: &str, output: &str) -> Config {
    let stated = if output == "rc-override" {
        let mut t = String::from(
            "source = \"config\"\n[command.channels]\naileron = 1\nelevator = 2\nthrottle = 3\nrudder = 4\n",
        );
        for a in ["aileron", "elevator", "throttle", "rudder"] {
            t += &format!(
                "[command.pwm.{a}]\nmin = 1000\ntrim = 1500\nmax = 2000\nreversed = false\n"
            );
        }
        t
    } else {
        String::new()
    };
    Config::from_toml(
            &format!(
                "[link]\naddress = \"udpin:0.0.0.0:14550\"\n[guidance]\nmode = \"{mode}\"\n[command]\noutput = \"{output}\"\n{modes}{stated}",
                modes = if output == "rc-override" {
                    "modes = [\"MANUAL\"]\n"
                } else {
                    ""
                }
            ),
            Path::new("test.toml"),
        )
        .unwrap()
}

/// Telemetry of a 3° approach at 75 m/s from 250 m, all samples received at `t`; from
/// `loss_from_s` the airspeed falls at 3 m/s² while the ground speed stays at 75 m/s (a
/// downburst's growing tailwind takes it: the compensated energy loss).
fn telemetry(t: f64, loss_from_s: f64, throttle: f64) -> Telemetry {
    telemetry_in(t, loss_from_s, throttle, 0)
}

/// [`telemetry`] with an armed ArduPlane's HEARTBEAT in flight mode `mode` (0 MANUAL,
/// 5 FBWA, 15 GUIDED).
fn telemetry_in(t: f64, loss_from_s: f64, throttle: f64, mode: u32) -> Telemetry {
    use shearguard_link::convert::Heartbeat;
    use shearguard_link::dialect::{MavAutopilot, MavModeFlag, MavState, MavType};
    let mut tel = Telemetry::new(GeoOrigin::new(47.0, 8.0, 400.0).unwrap());
    tel.heartbeat = Some(Heartbeat {
        received_s: t,
        mav_type: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        custom_mode: mode,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    let v = 75.0 - 3.0 * (t - loss_from_s).max(0.0);
    let vs = -4.0;
    let h = 250.0 + vs * t;
    tel.attitude = Some(Attitude {
        received_s: t,
        time_boot_s: t,
        euler: Euler {
            roll_rad: 0.0,
            pitch_rad: 2f64.to_radians(),
            yaw_rad: 0.0,
        },
        omega_body_radps: Vector3::zeros(),
    });
    tel.air_data = Some(AirData {
        received_s: t,
        airspeed_eas_mps: v * 0.99,
        airspeed_tas_mps: v,
        groundspeed_mps: 75.0,
        heading_rad: 0.0,
        throttle,
        alt_amsl_m: 400.0 + h,
        climb_rate_mps: vs,
    });
    tel.global_position = Some(GlobalPosition {
        received_s: t,
        time_boot_s: t,
        lat_deg: 47.0,
        lon_deg: 8.0,
        alt_amsl_m: 400.0 + h,
        height_m: h,
        position_ned_m: Vector3::new(-3000.0 + 75.0 * t, 0.0, -h),
        velocity_ned_mps: Vector3::new(75.0, 0.0, -vs),
        heading_rad: Some(0.0),
    });
    tel.aoa_ssa = Some(AoaSsa {
        received_s: t,
        time_s: t,
        alpha_rad: 5f64.to_radians(),
        beta_rad: 0.0,
    });
    tel.wind = Some(WindEstimate {
        received_s: t,
        wind_ned_mps: Vector3::zeros(),
        from_direction_rad: 0.0,
        horizontal_speed_mps: 0.0,
    });
    tel
}

fn texts(o: &GuidanceOutput) -> Vec<(MavSeverity, String)> {
    o.advisories
        .iter()
        .filter_map(statustext_of)
        .filter(|(_, _, _, seq)| *seq == 0)
        .map(|(s, t, _, _)| (s, t))
        .collect()
}

fn run(g: &mut Guidance, ticks: std::ops::Range<usize>, loss_from_s: f64) -> Vec<GuidanceOutput> {
    let mode = match g.config().command {
        CommandOutput::AttitudeTarget => 15,
        CommandOutput::RcOverride(_) => 0,
    };
    ticks
        .map(|k| {
            let t = k as f64 * 0.1;
            g.tick(&telemetry_in(t, loss_from_s, 0.3, mode), t + 0.02)
        })
        .collect()
}

/// The crew's own deceleration: [`telemetry`]'s airspeed loss from 2 s, but the ground
/// speed falls with it (no wind change: a pull-up's trade of speed for height, seen in the
/// airspeed and the inertial velocity alike).
fn manoeuvre(t: f64) -> Telemetry {
    let mut tel = telemetry_in(t, 2.0, 0.3, 0);
    let v = tel.air_data.unwrap().airspeed_tas_mps;
    let p = tel.global_position.as_mut().unwrap();
    p.velocity_ned_mps.x = v;
    p.position_ned_m.x = -3000.0 + 75.0 * t - 1.5 * (t - 2.0).max(0.0).powi(2);
    tel.air_data.as_mut().unwrap().groundspeed_mps = v;
    tel
}

/// The demo's defect at the daemon: a deceleration the inertial velocity shares raises no
/// warning with the default (compensated) detector, while the paper's trigger
/// (`energy_loss = "airspeed-rate"`) calls it an ENERGY LOSS within a second.
#[test]
fn a_manoeuvre_deceleration_warns_only_with_the_papers_trigger() {
    let first_warning = |detector: &str| {
        let cfg = Config::from_toml(
                &format!(
                    "[link]\naddress = \"udpin:0.0.0.0:14550\"\n[guidance]\nmode = \"advisory\"\n{detector}"
                ),
                Path::new("test.toml"),
            )
            .unwrap();
        let mut g = Guidance::new(cfg);
        (0..60).find_map(|k| {
            let t = k as f64 * 0.1;
            let o = g.tick(&manoeuvre(t), t + 0.02);
            (o.state == GuidanceState::Warning).then(|| (k, texts(&o)))
        })
    };
    assert_eq!(first_warning(""), None);
    let (k, t) =
        first_warning("[detector]\nenergy_loss = \"airspeed-rate\"\nenergy_hold_s = 0.0\n")
            .expect("the paper's trigger fires");
    assert!(k > 20 && k < 30, "{k}");
    assert!(t[0].1.starts_with("WINDSHEAR ESCAPE"), "{t:?}");
}

#[test]
fn energy_loss_raises_escape_and_commands_full_throttle() {
    let cfg = config("command", "rc-override");
    let CommandOutput::RcOverride(map) = cfg.command else {
        panic!()
    };
    let mut g = Guidance::new(cfg);
    let out = run(&mut g, 0..60, 2.0);
    // Nominal before the loss: no commands, no text.
    for o in &out[..20] {
        assert_eq!(o.state, GuidanceState::Nominal);
        assert!(o.command.is_none() && texts(o).is_empty());
    }
    let k = out
        .iter()
        .position(|o| o.state == GuidanceState::Warning)
        .expect("the energy-loss trigger fires");
    // The rate filter's lag, then the default 2 s hold (`energy_hold_s`).
    assert_eq!(
        shearguard_core::contract::detector::DetectorConfig::default().energy_hold_s,
        2.0
    );
    assert!(k > 40 && k < 50, "fires within 3 s of the loss: {k}");
    let t = texts(&out[k]);
    assert_eq!(t[0].0, MavSeverity::MAV_SEVERITY_CRITICAL);
    assert!(t[0].1.starts_with("WINDSHEAR ESCAPE"), "{t:?}");
    // The long trigger line is chunked and labelled in a later chunk.
    let all: String = out[k]
        .advisories
        .iter()
        .filter_map(statustext_of)
        .map(|(_, s, _, _)| s)
        .collect();
    // The shear (Ẇx = 3 m/s², F ≈ 0.3) is seen first by the instantaneous F (0.15 is
    // crossed before the compensated term's −2 m/s², both held 1 s).
    assert!(
        all.contains("RECOVERY PROCEDURE (FAA/BOEING)") && all.contains("F-FACTOR SUSTAINED"),
        "{all}"
    );
    // The step: the lever is at 0.3, so TOGA first.
    assert!(t.iter().any(|(_, s)| s.starts_with("TOGA THRUST")), "{t:?}");
    // RC override with full throttle from the trigger on.
    for o in &out[k..] {
        let Some(MavMessage::RC_CHANNELS_OVERRIDE(d)) = &o.command else {
            panic!("{:?} {:?}", o.command, texts(o))
        };
        assert_eq!(direct::channel(d, map.throttle.channel), Some(2000));
        assert_eq!(d.chan5_raw, u16::MAX);
    }
    // NAMED_VALUE_FLOAT: the advised pitch and throttle.
    let nv: Vec<(String, f32)> = out[k..].iter().flat_map(named).collect();
    assert!(nv.contains(&("ws_thr".to_string(), 1.0)), "{nv:?}");
    assert!(nv.contains(&("ws_state".to_string(), 2.0)));
    assert!(nv.iter().any(|(n, v)| n == "ws_pitch" && *v > 2.0));
}

#[test]
fn stale_telemetry_stops_commands_and_reports_once() {
    let mut g = Guidance::new(config("command", "rc-override"));
    let out = run(&mut g, 0..40, 1.0);
    assert!(out[39].command.is_some());
    // The link goes quiet: the last telemetry is from t = 3.9 s.
    let last = telemetry(3.9, 1.0, 0.3);
    let mut degraded_texts = 0;
    let mut releases = 0;
    for k in 1..30 {
        let now = 3.9 + 0.1 * k as f64;
        let o = g.tick(&last, now);
        if now - 3.9 > 0.5 + 1e-9 {
            assert!(o.command.is_none(), "no command at age {:.1}", now - 3.9);
            assert!(matches!(o.state, GuidanceState::Degraded(ref r) if r.starts_with("STALE")));
        }
        degraded_texts += texts(&o)
            .iter()
            .filter(|(s, t)| *s == MavSeverity::MAV_SEVERITY_ERROR && t.contains("UNAVAILABLE"))
            .count();
        releases += usize::from(o.release.is_some());
        if let Some(MavMessage::RC_CHANNELS_OVERRIDE(d)) = &o.release {
            assert_eq!((d.chan1_raw, d.chan3_raw), (0, 0), "handed back to RC");
        }
    }
    assert_eq!(degraded_texts, 1, "one degraded advisory, not one per tick");
    assert_eq!(releases, 1);
    // Fresh again: restored once, escape resumes (the warning is still latched).
    let o = g.tick(&telemetry(7.0, 1.0, 0.3), 7.02);
    assert!(texts(&o).iter().any(|(_, t)| t == "WS GUIDANCE RESTORED"));
    // Missing and non-finite samples are degraded too.
    let mut g = Guidance::new(config("command", "attitude-target"));
    let mut tel = telemetry(0.0, 1.0, 0.3);
    tel.wind = None;
    assert_eq!(
        g.tick(&tel, 0.0).state,
        GuidanceState::Degraded("NO WIND".into())
    );
    let mut tel = telemetry(0.0, 1.0, 0.3);
    tel.aoa_ssa.as_mut().unwrap().alpha_rad = f64::NAN;
    let o = g.tick(&tel, 0.0);
    assert_eq!(o.state, GuidanceState::Degraded("INVALID AOA".into()));
    assert!(texts(&o).is_empty(), "already reported");
    assert!(matches!(
        g.tick(&telemetry(0.0, 1.0, 0.3), f64::NAN).state,
        GuidanceState::Degraded(_)
    ));
}

#[test]
fn advisory_mode_never_commands() {
    for output in ["rc-override", "attitude-target"] {
        let mut g = Guidance::new(config("advisory", output));
        let out = run(&mut g, 0..80, 2.0);
        assert!(out.iter().any(|o| o.state == GuidanceState::Warning));
        assert!(
            out.iter()
                .all(|o| o.command.is_none() && o.release.is_none())
        );
    }
}

#[test]
fn attitude_target_mode_commands_pitch_and_thrust() {
    let mut g = Guidance::new(config("command", "attitude-target"));
    let out = run(&mut g, 0..80, 2.0);
    let cmds: Vec<_> = out
        .iter()
        .filter_map(|o| match &o.command {
            Some(MavMessage::SET_ATTITUDE_TARGET(d)) => Some(d.clone()),
            _ => None,
        })
        .collect();
    assert!(!cmds.is_empty());
    for d in &cmds {
        assert_eq!(d.thrust, 1.0);
        let pitch = 2.0 * f64::from(d.q[2]).atan2(f64::from(d.q[0]));
        assert!(pitch.to_degrees() > 1.0 && pitch.to_degrees() <= 15.0 + 1e-3);
    }
    // Rotating at 2.5°/s towards 15°.
    let last = cmds.last().unwrap();
    assert!(f64::from(last.q[2]) > f64::from(cmds[0].q[2]));
}

const SOP: &str = r#"
format = "shearguard-sop/1"
title = "Test escape"

[trigger]
warning = true

[[rule]]
id = 1
if = { pitch_deg = { at_most = 10.0 } }
then = { thrust = "toga", pitch_target_deg = 15.0, roll = "wings-level" }

[[rule]]
id = 2
if = {}
then = { thrust = "hold", pitch = "hold", roll = "wings-level" }
"#;

#[test]
fn sop_steps_are_the_advisory_and_its_targets_published() {
    let mut g = Guidance::new(config("advisory", "rc-override"));
    g.sop = Some(Sop::from_toml_str(SOP).unwrap());
    let out = run(&mut g, 0..60, 2.0);
    let k = out
        .iter()
        .position(|o| o.state == GuidanceState::Warning)
        .unwrap();
    let t = texts(&out[k]);
    assert!(
        t[0].1.starts_with("WINDSHEAR ESCAPE: SOP TEST ESCAPE"),
        "{t:?}"
    );
    // The telemetry's pitch is 2 deg: rule 1, whose text comes first (≤ 50 bytes: the
    // first chunk holds all of it).
    let rule1 = Sop::from_toml_str(SOP).unwrap().rules[0].step_text();
    assert!(t[1].1.starts_with(&rule1), "{t:?}");
    let all: String = out[k]
        .advisories
        .iter()
        .filter_map(statustext_of)
        .map(|(_, s, _, _)| s)
        .collect();
    assert!(
        all.contains("| SOP R1 |") && !all.contains(advisory::PROCEDURE_LABEL),
        "{all}"
    );
    let nv: Vec<(String, f32)> = out[k..].iter().flat_map(named).collect();
    assert!(nv.contains(&("ws_pitch".into(), 15.0)), "{nv:?}");
    assert!(nv.contains(&("ws_thr".into(), 1.0)), "{nv:?}");
    // Rule 2 (pitch held) once the aircraft is above 10 deg: a new step, rate 0.
    let st = g
        .sop()
        .unwrap()
        .step(&Observation {
            pitch_rad: 12f64.to_radians(),
            ..obs_at(5.0)
        })
        .unwrap();
    assert_eq!(st.rule, 2);
    assert_eq!(sop_targets(&st), vec![(SOP_PITCH_RATE, 0.0)]);
}

fn obs_at(t: f64) -> Observation {
    Observation {
        t_s: t,
        airspeed_mps: 70.0,
        airspeed_rate_mps2: -2.5,
        compensated_airspeed_rate_mps2: -2.5,
        height_m: 250.0,
        vertical_speed_mps: -4.0,
        pitch_rad: 0.05,
        roll_rad: 0.0,
        yaw_rad: 0.0,
        rates_body_radps: [0.0; 3],
        alpha_rad: 0.1,
        beta_rad: 0.0,
        throttle: 0.3,
        elevator_rad: 0.0,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
        f_factor: 0.0,
        f_factor_1km: 0.0,
    }
}

/// A stand-in policy: full nose-up elevator and right aileron, recording what it saw.
struct Recorder(std::sync::Arc<std::sync::Mutex<Vec<Observation>>>);

impl Controller for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn reset(&mut self, _ctx: &EpisodeContext) {}
    fn command(&mut self, i: &ControlInput) -> Controls {
        self.0.lock().unwrap().push(i.obs);
        Controls {
            throttle: 1.0,
            elevator_rad: -1.0,
            aileron_rad: 1.0,
            rudder_rad: 0.0,
        }
    }
}

#[test]
fn a_policy_commands_and_sees_the_estimated_surfaces() {
    let cfg = config("command", "rc-override");
    let profile = cfg.profile.clone();
    let CommandOutput::RcOverride(map) = cfg.command else {
        panic!()
    };
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let mut cfg = cfg;
    // The bare policy's commands (the monitor's are tested in `control::rta`).
    cfg.rta = shearguard_guidance::control::rta::RtaMode::Off;
    let mut g = Guidance::with_policy(cfg, Some(Box::new(Recorder(seen.clone()))));
    assert_eq!(g.commander(), "recorder");
    let out = run(&mut g, 0..60, 2.0);
    let cmds: Vec<_> = out
        .iter()
        .filter_map(|o| match &o.command {
            Some(MavMessage::RC_CHANNELS_OVERRIDE(d)) => Some(d.clone()),
            _ => None,
        })
        .collect();
    assert!(!cmds.is_empty());
    // The policy's full nose-up elevator, clipped to the profile: channel 2 at the top
    // (ArduPilot: larger PWM = pitch up).
    for d in &cmds {
        assert_eq!(direct::channel(d, map.elevator.channel), Some(2000));
        assert_eq!(direct::channel(d, map.aileron.channel), Some(2000));
    }
    // The surfaces it saw move from trim at the profile's rate limits, 0.1 s per tick.
    let seen = seen.lock().unwrap();
    assert!(seen.len() >= 3);
    assert_eq!(seen[0].elevator_rad, 0.0);
    for w in seen.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        let de = w[1].elevator_rad - w[0].elevator_rad;
        let want =
            (profile.elevator.rate_radps * dt).min(w[0].elevator_rad - profile.elevator.min_rad);
        assert!(
            (de + want).abs() < 1e-9,
            "elevator step {de}, want {}",
            -want
        );
        assert!(w[1].elevator_rad >= profile.elevator.min_rad - 1e-12);
        assert!(w[1].aileron_rad <= profile.aileron.max_rad + 1e-12);
        assert!(w[1].aileron_rad >= w[0].aileron_rad);
    }
    assert!((g.surface_estimate().elevator_rad - seen.last().unwrap().elevator_rad).abs() < 0.1);
    drop(seen);
    // Stale: released, and the estimate relaxes towards trim.
    let last = telemetry(5.9, 2.0, 0.3);
    let before = g.surface_estimate().elevator_rad;
    for k in 1..12 {
        g.tick(&last, 5.9 + 0.1 * k as f64);
    }
    assert!(g.surface_estimate().elevator_rad > before);
    assert!(!g.is_commanding());
    // Nothing to release any more: only the (chunked) WARNING.
    let stop = g.stop();
    assert!(stop.iter().all(|m| matches!(m, MavMessage::STATUSTEXT(d)
            if d.severity == MavSeverity::MAV_SEVERITY_WARNING)));
    assert!(
        statustext_of(&stop[0])
            .unwrap()
            .1
            .starts_with("WS GUIDANCE OFF")
    );
}

#[test]
fn deterministic() {
    let go = || {
        let mut g = Guidance::new(config("command", "rc-override"));
        let mut out = run(&mut g, 0..60, 2.0);
        let last = telemetry(5.9, 2.0, 0.3);
        out.extend((1..10).map(|k| g.tick(&last, 5.9 + 0.1 * k as f64)));
        out.extend(run(&mut g, 70..90, 2.0));
        out
    };
    let (a, b) = (go(), go());
    assert_eq!(a.len(), b.len());
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(a, b);
}

/// Issue: a warning on the runway at 1 kt and TOGA commanded there; at boot, a nose-high
/// settling EKF at 7 kt. Nothing is raised or commanded with the gate closed.
#[test]
fn nothing_is_raised_or_commanded_on_the_ground_disarmed_or_at_boot() {
    let mut g = Guidance::new(config("command", "rc-override"));
    let ground = |t: f64, armed: bool, v: f64, pitch_deg: f64| {
        let mut tel = telemetry_in(t, 0.0, 0.0, 0);
        if !armed {
            tel.heartbeat.as_mut().unwrap().base_mode =
                shearguard_link::dialect::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        }
        let a = tel.air_data.as_mut().unwrap();
        a.airspeed_tas_mps = v + 0.3 * (t * 7.0).sin();
        a.airspeed_eas_mps = a.airspeed_tas_mps;
        let p = tel.global_position.as_mut().unwrap();
        p.height_m = 0.0;
        p.velocity_ned_mps = Vector3::new(v, 0.0, 0.0);
        tel.attitude.as_mut().unwrap().euler.pitch_rad = pitch_deg.to_radians();
        tel
    };
    for k in 0..600 {
        let t = f64::from(k) * 0.1;
        // Disarmed at boot (nose-high EKF, 7 kt), then armed on the runway at 1 kt.
        let tel = if t < 20.0 {
            ground(t, false, 3.6, 70.0)
        } else {
            ground(t, true, 0.5, 0.0)
        };
        let o = g.tick(&tel, t + 0.02);
        assert!(o.command.is_none(), "{t}: {:?}", o.command);
        assert_ne!(o.state, GuidanceState::Warning, "{t}: {:?}", texts(&o));
    }
    assert!(g.gate_closed().is_some());
    // Forced escape (tests only) still waits for the gate.
    let mut cfg = config("command", "rc-override");
    cfg.forced_escape = true;
    let mut g = Guidance::new(cfg);
    let o = g.tick(&ground(1.0, true, 30.0, 0.0), 1.02);
    assert_eq!(o.state, GuidanceState::Nominal);
    let o = g.tick(&telemetry_in(1.1, 100.0, 0.3, 0), 1.12);
    assert_eq!(o.state, GuidanceState::Warning);
}

/// Command-mode guidance with a forced escape, commanding in FBWA only, flown by `policy`
/// (`None`: the procedure), with the conventions of the config and ArduPlane's default FBWA
/// limits (25 / −20 / 65°).
fn fbwa_guidance(policy: Option<Box<dyn Controller>>) -> Guidance {
    let mut cfg = config("command", "rc-override");
    cfg.command_modes = vec![CommandMode::Fbwa];
    cfg.forced_escape = true;
    let CommandOutput::RcOverride(map) = cfg.command else {
        panic!()
    };
    let mut g = match policy {
        Some(p) => Guidance::with_policy(cfg.clone(), Some(p)),
        None => Guidance::new(cfg.clone()),
    };
    let mut c = conventions::from_config(&cfg, map);
    c.limits = Some(conventions::AttitudeLimits {
        pitch_max_rad: 25f64.to_radians(),
        pitch_min_rad: -20f64.to_radians(),
        roll_rad: 65f64.to_radians(),
    });
    g.set_conventions(Some(c));
    g
}

#[test]
fn commands_only_in_the_listed_modes_fbwa_sticks_are_ramped_demands() {
    let mut g = fbwa_guidance(None);
    // In AUTO: advisory only, said once.
    let mut said = 0;
    for k in 0..20 {
        let t = f64::from(k) * 0.1;
        let o = g.tick(&telemetry_in(t, 100.0, 0.3, 10), t + 0.02);
        assert!(o.command.is_none());
        said += texts(&o)
            .iter()
            .filter(|(_, s)| s == "WS ADVISORY ONLY IN AUTO: COMMANDS IN FBWA")
            .count();
    }
    assert_eq!(said, 1);
    // In FBWA: the pitch stick moves from the current pitch (2 deg) toward the target at
    // 5 deg/s, never jumping to an end.
    let mut ch2 = Vec::new();
    for k in 20..80 {
        let t = f64::from(k) * 0.1;
        let o = g.tick(&telemetry_in(t, 100.0, 0.3, 5), t + 0.02);
        let Some(MavMessage::RC_CHANNELS_OVERRIDE(d)) = &o.command else {
            panic!("{t}: {:?}", texts(&o))
        };
        ch2.push(direct::channel(d, 2).unwrap());
        assert_eq!(direct::channel(d, 3), Some(2000), "TOGA direct");
    }
    // The demand started at the warning from the pitch then (2 deg → 1540 µs) and has
    // moved 0.5 deg per tick since (2 s in AUTO), toward the procedure's target.
    assert!((1540..=1700).contains(&ch2[0]), "{ch2:?}");
    for w in ch2.windows(2) {
        // 5 deg/s over 0.1 s = 0.5 deg = 10 µs at 25 deg per 500 µs.
        assert!(w[1] >= w[0] && w[1] - w[0] <= 11, "{ch2:?}");
    }
    let target_deg = g.procedure.pitch_reference_rad().unwrap().to_degrees();
    let want = 1500.0 + target_deg / 25.0 * 500.0;
    assert!(
        (f64::from(*ch2.last().unwrap()) - want).abs() <= 2.0,
        "{ch2:?} vs {want}"
    );
    // Back to AUTO mid-escape: the override is handed back.
    let o = g.tick(&telemetry_in(8.0, 100.0, 0.3, 10), 8.02);
    assert!(o.command.is_none() && o.release.is_some());
}

#[test]
fn in_fbwa_the_demand_is_the_controllers_own_pitch_reference() {
    // A law under the monitor (as `[guidance] controller = "rta:toga-pitch:6"`): the FBWA
    // pitch stick goes to the law's 6°, not to the procedure's target (which the advisory
    // still states), and a controller without a pitch reference (the procedure itself) is
    // given the procedure's.
    let run = |policy: Option<&str>| {
        let mut g = fbwa_guidance(policy.map(|s| shearguard_guidance::control::build(s).unwrap()));
        let mut last = 0;
        for k in 0..120 {
            let t = f64::from(k) * 0.1;
            let o = g.tick(&telemetry_in(t, 100.0, 0.3, 5), t + 0.02);
            if let Some(MavMessage::RC_CHANNELS_OVERRIDE(d)) = &o.command {
                last = direct::channel(d, 2).unwrap();
            }
        }
        let procedure_deg = g.procedure.pitch_reference_rad().unwrap().to_degrees();
        (f64::from(last), procedure_deg)
    };
    let stick = |deg: f64| 1500.0 + deg / 25.0 * 500.0;
    let (law, procedure_deg) = run(Some("toga-pitch:6"));
    assert!(procedure_deg > 8.0, "{procedure_deg}");
    assert!((law - stick(6.0)).abs() <= 2.0, "{law} vs {}", stick(6.0));
    let (proc_only, procedure_deg) = run(None);
    assert!(
        (proc_only - stick(procedure_deg)).abs() <= 2.0,
        "{proc_only} vs {}",
        stick(procedure_deg)
    );
}

#[test]
fn no_error_during_the_startup_grace() {
    let mut g = Guidance::new(config("advisory", "rc-override"));
    let empty = Telemetry::new(GeoOrigin::new(47.0, 8.0, 400.0).unwrap());
    let mut errors = Vec::new();
    // No autopilot for 10 s: nothing said; then its HEARTBEAT alone: said 5 s later.
    for k in 0..100 {
        let o = g.tick(&empty, f64::from(k) * 0.1);
        assert!(texts(&o).is_empty(), "{:?}", texts(&o));
    }
    let mut hb_only = telemetry_in(0.0, 100.0, 0.3, 0);
    hb_only.attitude = None;
    for k in 100..180 {
        let t = f64::from(k) * 0.1;
        hb_only.heartbeat.as_mut().unwrap().received_s = t;
        let o = g.tick(&hb_only, t);
        if texts(&o)
            .iter()
            .any(|(sev, _)| *sev == MavSeverity::MAV_SEVERITY_ERROR)
        {
            errors.push(t);
        }
    }
    // Said once, after the 5 s grace, not at 0 s.
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0] >= 10.0 + STARTUP_GRACE_S - 1e-9, "{errors:?}");
}

fn named(o: &GuidanceOutput) -> Vec<(String, f32)> {
    o.advisories
        .iter()
        .filter_map(|m| match m {
            MavMessage::NAMED_VALUE_FLOAT(d) => {
                Some((d.name.to_str().unwrap().to_string(), d.value))
            }
            _ => None,
        })
        .collect()
}

/// A burst of missing telemetry in the warning neither clears it nor raises it again: the
/// daemon says the data are stale and the warning held (ERROR, one message each), publishes
/// `ws_state` 1 with `ws_level` still 2 at the advisory rate (no F: none is fresh), and the
/// escape goes on — no second trigger — when fresh data return; the clear needs the detector's
/// quiet time on fresh samples only.
#[test]
fn stale_data_in_the_warning_hold_it_and_say_so() {
    let cfg = config("advisory", "rc-override");
    let clear_after_s = cfg.detector.clear_after_s;
    let mut g = Guidance::new(cfg);
    let out = run(&mut g, 0..50, 1.0);
    assert_eq!(out[49].state, GuidanceState::Warning);
    let last = telemetry(4.9, 1.0, 0.3);
    let mut said = Vec::new();
    let mut levels = Vec::new();
    for k in 1..=30 {
        let now = 4.9 + 0.1 * f64::from(k);
        let o = g.tick(&last, now);
        assert_ne!(
            o.state,
            GuidanceState::Nominal,
            "never cleared on stale data"
        );
        said.extend(texts(&o));
        // Past the staleness limit (0.5 s): degraded.
        if now - 4.9 > 0.5 + 1e-9 {
            assert!(
                matches!(o.state, GuidanceState::Degraded(_)),
                "{:?}",
                o.state
            );
            levels.extend(named(&o));
        }
    }
    let errors: Vec<&String> = said
        .iter()
        .filter(|(s, _)| *s == MavSeverity::MAV_SEVERITY_ERROR)
        .map(|(_, t)| t)
        .collect();
    assert_eq!(errors.len(), 2, "{said:?}");
    assert!(errors[0].starts_with("WS GUIDANCE UNAVAILABLE: STALE"));
    assert_eq!(errors[1], "WS DATA STALE: WINDSHEAR WARNING HELD");
    assert!(errors[1].len() <= advisory::STATUSTEXT_LEN);
    assert!(
        !said.iter().any(|(_, t)| t.starts_with("WINDSHEAR")),
        "no trigger, no clear: {said:?}"
    );
    // 2 Hz: about five sets in 2.5 s degraded, each state 1 and level 2, no F.
    let states: Vec<f32> = levels
        .iter()
        .filter(|(n, _)| n == names::STATE)
        .map(|v| v.1)
        .collect();
    assert!((4..=6).contains(&states.len()), "{levels:?}");
    assert!(states.iter().all(|&v| v == 1.0), "{levels:?}");
    assert!(
        levels
            .iter()
            .filter(|(n, _)| n == names::LEVEL)
            .all(|&(_, v)| v == 2.0),
        "{levels:?}"
    );
    assert!(
        !levels
            .iter()
            .any(|(n, _)| n == names::F || n == names::F_1KM)
    );
    // Fresh again, and the air mass calm from now on (no more loss): restored, the escape
    // goes on (no second trigger), and the clear comes only after `clear_after_s` of fresh
    // quiet samples — the 3 s gap is no evidence.
    let calm = |t: f64| {
        let mut tel = telemetry(t, 1.0, 0.3);
        let v = 75.0 - 3.0 * 3.9;
        let a = tel.air_data.as_mut().unwrap();
        a.airspeed_tas_mps = v;
        a.airspeed_eas_mps = 0.99 * v;
        tel
    };
    let mut restored_s = None;
    let mut clear_s = None;
    for k in 0..150 {
        let t = 8.0 + 0.1 * f64::from(k);
        let o = g.tick(&calm(t), t + 0.02);
        for (s, text) in texts(&o) {
            if text == advisory::restored_text() {
                restored_s.get_or_insert(t);
            }
            assert!(!text.starts_with("WINDSHEAR ESCAPE"), "a second trigger");
            if text.starts_with("WINDSHEAR CLEAR") {
                assert_eq!(s, MavSeverity::MAV_SEVERITY_NOTICE);
                clear_s.get_or_insert(t);
            }
        }
        if clear_s.is_none() {
            assert_eq!(o.state, GuidanceState::Warning, "at {t}");
        }
    }
    let (r, c) = (restored_s.expect("restored"), clear_s.expect("cleared"));
    assert_eq!(r, 8.0);
    assert!(
        c - r >= clear_after_s - 0.1 - 1e-9,
        "cleared {c} after restore {r}"
    );
}

/// The caution is held through stale data as the warning is, said as such.
#[test]
fn the_held_line_names_the_level_and_fits_one_message() {
    for (level, reason, want) in [
        (
            advisory::Level::Warning,
            "STALE AIR DATA 0.6 S",
            "WS DATA STALE: WINDSHEAR WARNING HELD",
        ),
        (
            advisory::Level::Caution,
            "NO ATTITUDE",
            "WS DATA STALE: WINDSHEAR CAUTION HELD",
        ),
        (
            advisory::Level::Warning,
            "INVALID AOA",
            "WS DATA INVALID: WINDSHEAR WARNING HELD",
        ),
    ] {
        let t = advisory::held_text(level, reason);
        assert_eq!(t, want);
        assert!(t.len() <= advisory::STATUSTEXT_LEN);
    }
    assert!(advisory::old_frames_text(u64::MAX).len() <= advisory::STATUSTEXT_LEN);
}

/// Frames dropped for their order are said on STATUSTEXT (NOTICE), at most once per
/// [`OLD_FRAMES_NOTICE_GAP_S`], with the count since the last notice; in calm flight they
/// change nothing else.
#[test]
fn old_frames_are_said_at_most_every_ten_seconds() {
    let mut g = Guidance::new(config("advisory", "rc-override"));
    let mut notices = Vec::new();
    for k in 0..250 {
        let t = f64::from(k) * 0.1;
        if k % 10 == 3 {
            g.old_frame_dropped();
            g.old_frame_dropped();
        }
        // No loss: calm flight.
        let o = g.tick(&telemetry(t, f64::INFINITY, 0.3), t + 0.02);
        assert_eq!(o.state, GuidanceState::Nominal);
        for (s, text) in texts(&o) {
            assert_eq!(s, MavSeverity::MAV_SEVERITY_NOTICE, "{text}");
            notices.push((k, text));
        }
    }
    assert_eq!(
        notices,
        vec![
            (3, advisory::old_frames_text(2)),
            (103, advisory::old_frames_text(20)),
            (203, advisory::old_frames_text(20)),
        ]
    );
}
