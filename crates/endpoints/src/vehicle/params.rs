//! A MAVLink parameter table (pure): named values the endpoint answers for, as an autopilot
//! does (MAVLink parameter protocol, <https://mavlink.io/en/services/parameter.html>).
//!
//! - PARAM_REQUEST_READ: by name when `param_index` is −1, else by index; an unknown name or
//!   index gets no answer (as ArduPilot).
//! - PARAM_REQUEST_LIST: every parameter, in index order.
//! - PARAM_SET: a known, writable name with a value its type and range hold is stored; the
//!   answer is always the (new or unchanged) current value, so a refused set is visible to
//!   the sender as the old value coming back. An unknown name gets no answer.
//! - PARAM_VALUE carries `param_index` and `param_count`; `param_id` is NUL-terminated when
//!   shorter than 16 bytes (not when exactly 16). Values are sent as the float they are
//!   (ArduPilot's encoding, not bytewise).
//!
//! [`ParamTable::arduplane_rc`] holds the parameters a companion needs to command by RC
//! override, with ArduPlane's defaults. Other parameters can be added with
//! [`ParamTable::add`].

use shearguard_link::MavMessage;
use shearguard_link::dialect::{MavParamType, PARAM_VALUE_DATA};

/// Longest parameter name (MAVLink `param_id`, 16 bytes).
pub const MAX_NAME_LEN: usize = 16;

/// A parameter that cannot be added or set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// Empty, longer than 16 bytes, or not printable ASCII.
    #[error("parameter name `{0}`: 1..=16 printable ASCII characters")]
    BadName(String),
    /// Already in the table.
    #[error("parameter `{0}` already exists")]
    Duplicate(String),
    /// Not in the table.
    #[error("no parameter `{0}`")]
    Unknown(String),
    /// Read-only.
    #[error("parameter `{0}` is read-only")]
    ReadOnly(String),
    /// Not a value of the parameter's type and range.
    #[error("parameter `{name}`: {value} is not allowed ({reason})")]
    BadValue {
        /// The parameter.
        name: String,
        /// The value.
        value: f32,
        /// Why.
        reason: String,
    },
}

/// One parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Name (≤ 16 ASCII characters).
    pub name: String,
    /// MAVLink type.
    pub kind: MavParamType,
    /// Current value.
    pub value: f32,
    /// Refuse PARAM_SET.
    pub read_only: bool,
    /// Allowed range (inclusive).
    pub range: (f32, f32),
}

/// The range a MAVLink integer type holds (floats: everything finite).
fn type_range(kind: MavParamType) -> (f32, f32) {
    use MavParamType::*;
    match kind {
        MAV_PARAM_TYPE_UINT8 => (0.0, 255.0),
        MAV_PARAM_TYPE_INT8 => (-128.0, 127.0),
        MAV_PARAM_TYPE_UINT16 => (0.0, 65535.0),
        MAV_PARAM_TYPE_INT16 => (-32768.0, 32767.0),
        MAV_PARAM_TYPE_UINT32 => (0.0, u32::MAX as f32),
        MAV_PARAM_TYPE_INT32 => (i32::MIN as f32, i32::MAX as f32),
        MAV_PARAM_TYPE_UINT64 => (0.0, u64::MAX as f32),
        MAV_PARAM_TYPE_INT64 => (i64::MIN as f32, i64::MAX as f32),
        MAV_PARAM_TYPE_REAL32 | MAV_PARAM_TYPE_REAL64 => (f32::MIN, f32::MAX),
    }
}

fn is_integer(kind: MavParamType) -> bool {
    !matches!(
        kind,
        MavParamType::MAV_PARAM_TYPE_REAL32 | MavParamType::MAV_PARAM_TYPE_REAL64
    )
}

/// The name in a `param_id` (up to the first NUL, at most 16 bytes).
pub fn param_name(id: &[u8; 16]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(MAX_NAME_LEN);
    String::from_utf8_lossy(&id[..end]).into_owned()
}

/// A name as a `param_id` (NUL-padded; no NUL when exactly 16 bytes).
pub fn param_id(name: &str) -> [u8; 16] {
    let mut id = [0u8; 16];
    let b = name.as_bytes();
    let n = b.len().min(MAX_NAME_LEN);
    id[..n].copy_from_slice(&b[..n]);
    id
}

/// The table (index = insertion order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamTable {
    params: Vec<Param>,
}

impl ParamTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a parameter; returns its index.
    ///
    /// # Errors
    /// [`ParamError`] for a bad or duplicate name, or a value outside `range` or its type.
    pub fn add(
        &mut self,
        name: &str,
        kind: MavParamType,
        value: f32,
        read_only: bool,
        range: Option<(f32, f32)>,
    ) -> Result<usize, ParamError> {
        if name.is_empty()
            || name.len() > MAX_NAME_LEN
            || !name.bytes().all(|b| b.is_ascii_graphic())
        {
            return Err(ParamError::BadName(name.into()));
        }
        if self.index_of(name).is_some() {
            return Err(ParamError::Duplicate(name.into()));
        }
        let (tlo, thi) = type_range(kind);
        let range = range.map_or((tlo, thi), |(lo, hi)| (lo.max(tlo), hi.min(thi)));
        let p = Param {
            name: name.into(),
            kind,
            value,
            read_only,
            range,
        };
        Self::check(&p, value)?;
        self.params.push(p);
        Ok(self.params.len() - 1)
    }

    fn check(p: &Param, v: f32) -> Result<(), ParamError> {
        let bad = |reason: String| ParamError::BadValue {
            name: p.name.clone(),
            value: v,
            reason,
        };
        if !v.is_finite() {
            return Err(bad("not finite".into()));
        }
        if is_integer(p.kind) && v.fract() != 0.0 {
            return Err(bad(format!("{:?} takes integers", p.kind)));
        }
        if v < p.range.0 || v > p.range.1 {
            return Err(bad(format!("outside {}..={}", p.range.0, p.range.1)));
        }
        Ok(())
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Index of `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }

    /// Value of `name`.
    pub fn get(&self, name: &str) -> Option<f32> {
        self.index_of(name).map(|i| self.params[i].value)
    }

    /// The parameters, in index order.
    pub fn params(&self) -> &[Param] {
        &self.params
    }

    /// Set `name` as a PARAM_SET would (read-only refused).
    ///
    /// # Errors
    /// [`ParamError`]: unknown, read-only, or a value its type or range does not hold.
    pub fn set(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        let i = self
            .index_of(name)
            .ok_or_else(|| ParamError::Unknown(name.into()))?;
        if self.params[i].read_only {
            return Err(ParamError::ReadOnly(name.into()));
        }
        self.force(name, value)
    }

    /// Set `name` even if read-only (the owner's own change, e.g. from the command line).
    ///
    /// # Errors
    /// [`ParamError`]: unknown, or a value its type or range does not hold.
    pub fn force(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        let i = self
            .index_of(name)
            .ok_or_else(|| ParamError::Unknown(name.into()))?;
        Self::check(&self.params[i], value)?;
        self.params[i].value = value;
        Ok(())
    }

    /// PARAM_VALUE of the parameter at `index`.
    pub fn value_message(&self, index: usize) -> Option<MavMessage> {
        let p = self.params.get(index)?;
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: p.value,
            param_count: u16::try_from(self.params.len()).unwrap_or(u16::MAX),
            param_index: u16::try_from(index).unwrap_or(u16::MAX),
            param_id: param_id(&p.name).into(),
            param_type: p.kind,
        }))
    }

    /// Answer a parameter-protocol message (already checked to be addressed to us): `None`
    /// if `msg` is not one, else the PARAM_VALUEs to send (possibly none) and whether a
    /// value changed.
    pub fn handle(&mut self, msg: &MavMessage) -> Option<(Vec<MavMessage>, bool)> {
        match msg {
            MavMessage::PARAM_REQUEST_READ(r) => {
                let index = if r.param_index < 0 {
                    self.index_of(&param_name(&r.param_id))
                } else {
                    Some(r.param_index as usize)
                };
                Some((
                    index
                        .and_then(|i| self.value_message(i))
                        .into_iter()
                        .collect(),
                    false,
                ))
            }
            MavMessage::PARAM_REQUEST_LIST(_) => Some((
                (0..self.params.len())
                    .filter_map(|i| self.value_message(i))
                    .collect(),
                false,
            )),
            MavMessage::PARAM_SET(s) => {
                let name = param_name(&s.param_id);
                let Some(i) = self.index_of(&name) else {
                    return Some((Vec::new(), false));
                };
                let before = self.params[i].value;
                let changed = self.set(&name, s.param_value).is_ok() && before != s.param_value;
                Some((self.value_message(i).into_iter().collect(), changed))
            }
            _ => None,
        }
    }

    /// The parameters a companion needs to command by RC override, with ArduPlane's defaults
    /// except where stated: `RCMAP_ROLL/PITCH/THROTTLE/YAW` (1, 2, 3, 4; from `map`),
    /// `RC1…RC16_MIN/TRIM/MAX/REVERSED` (1100/1500/1900/0, `RC_Channel.cpp`),
    /// `MAV_GCS_SYSID` (255; ArduPilot 4.7's name for `SYSID_MYGCS`), `RC_OVERRIDE_TIME`
    /// (ArduPlane 3 s; here `override_time_s`) and the FBWA limits `PTCH_LIM_MAX_DEG` 25,
    /// `PTCH_LIM_MIN_DEG` −20, `ROLL_LIMIT_DEG` 65 (read-only). RCMAP_* and MAV_GCS_SYSID are read-only (ArduPilot applies RCMAP after a reboot; the
    /// endpoint takes both from its command line).
    ///
    /// # Panics
    /// Never for channel numbers 1–16 (the names and defaults are fixed).
    pub fn arduplane_rc(map: [u8; 4], gcs_sysid: u8, override_time_s: f32) -> Self {
        use MavParamType::*;
        let mut t = Self::new();
        let names = ["RCMAP_ROLL", "RCMAP_PITCH", "RCMAP_THROTTLE", "RCMAP_YAW"];
        for (name, ch) in names.iter().zip(map) {
            t.add(
                name,
                MAV_PARAM_TYPE_INT8,
                f32::from(ch),
                true,
                Some((1.0, 16.0)),
            )
            .expect("fixed names");
        }
        for n in 1..=16 {
            let pwm = Some((800.0, 2200.0));
            t.add(
                &format!("RC{n}_MIN"),
                MAV_PARAM_TYPE_INT16,
                1100.0,
                false,
                pwm,
            )
            .expect("fixed names");
            t.add(
                &format!("RC{n}_TRIM"),
                MAV_PARAM_TYPE_INT16,
                1500.0,
                false,
                pwm,
            )
            .expect("fixed names");
            t.add(
                &format!("RC{n}_MAX"),
                MAV_PARAM_TYPE_INT16,
                1900.0,
                false,
                pwm,
            )
            .expect("fixed names");
            t.add(
                &format!("RC{n}_REVERSED"),
                MAV_PARAM_TYPE_INT8,
                0.0,
                false,
                Some((0.0, 1.0)),
            )
            .expect("fixed names");
        }
        t.add(
            "MAV_GCS_SYSID",
            MAV_PARAM_TYPE_INT16,
            f32::from(gcs_sysid),
            true,
            Some((1.0, 255.0)),
        )
        .expect("fixed names");
        // FBWA's stick scaling, ArduPlane 4.7 defaults (`Parameters.cpp`, as read from SITL).
        for (name, v, range) in [
            ("PTCH_LIM_MAX_DEG", 25.0, (0.0, 90.0)),
            ("PTCH_LIM_MIN_DEG", -20.0, (-90.0, 0.0)),
            ("ROLL_LIMIT_DEG", 65.0, (0.0, 90.0)),
        ] {
            t.add(name, MAV_PARAM_TYPE_REAL32, v, true, Some(range))
                .expect("fixed names");
        }
        t.add(
            "RC_OVERRIDE_TIME",
            MAV_PARAM_TYPE_REAL32,
            override_time_s,
            false,
            Some((-1.0, 120.0)),
        )
        .expect("fixed names");
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::{
        PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    };

    fn value(m: &MavMessage) -> (String, f32, u16, u16, MavParamType) {
        match m {
            MavMessage::PARAM_VALUE(v) => (
                param_name(&v.param_id),
                v.param_value,
                v.param_index,
                v.param_count,
                v.param_type,
            ),
            other => panic!("{other:?}"),
        }
    }

    fn read(name: &str, index: i16) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: param_id(name).into(),
        })
    }

    fn set(name: &str, v: f32) -> MavMessage {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: v,
            target_system: 1,
            target_component: 1,
            param_id: param_id(name).into(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT8,
        })
    }

    #[test]
    fn names_are_checked_and_16_bytes_fit_without_nul() {
        let mut t = ParamTable::new();
        let sixteen = "ABCDEFGHIJKLMNOP";
        assert_eq!(
            t.add(
                sixteen,
                MavParamType::MAV_PARAM_TYPE_REAL32,
                1.5,
                false,
                None
            ),
            Ok(0)
        );
        assert_eq!(
            param_id(sixteen),
            *sixteen.as_bytes().first_chunk().unwrap()
        );
        assert_eq!(param_name(&param_id(sixteen)), sixteen);
        for bad in ["", "ABCDEFGHIJKLMNOPQ", "A B", "É"] {
            assert!(
                matches!(
                    t.add(bad, MavParamType::MAV_PARAM_TYPE_REAL32, 0.0, false, None),
                    Err(ParamError::BadName(_))
                ),
                "{bad}"
            );
        }
        assert!(matches!(
            t.add(
                sixteen,
                MavParamType::MAV_PARAM_TYPE_REAL32,
                0.0,
                false,
                None
            ),
            Err(ParamError::Duplicate(_))
        ));
        assert!(matches!(
            t.add("I8", MavParamType::MAV_PARAM_TYPE_INT8, 200.0, false, None),
            Err(ParamError::BadValue { .. })
        ));
    }

    #[test]
    fn read_by_name_and_index_list_and_set() {
        let mut t = ParamTable::arduplane_rc([1, 2, 3, 4], 255, 3.0);
        assert_eq!(t.len(), 4 + 16 * 4 + 2 + 3);
        let n = t.len() as u16;
        // By name (index −1).
        let (out, _) = t.handle(&read("RC2_REVERSED", -1)).unwrap();
        let (name, v, i, count, kind) = value(&out[0]);
        assert_eq!(
            (name.as_str(), v, count, kind),
            ("RC2_REVERSED", 0.0, n, MavParamType::MAV_PARAM_TYPE_INT8)
        );
        // By index (the name is then ignored).
        let (out, _) = t.handle(&read("whatever", i as i16)).unwrap();
        assert_eq!(value(&out[0]).0, "RC2_REVERSED");
        for (name, want) in [
            ("RCMAP_PITCH", 2.0),
            ("RC2_MIN", 1100.0),
            ("RC2_TRIM", 1500.0),
            ("RC2_MAX", 1900.0),
            ("MAV_GCS_SYSID", 255.0),
            ("RC_OVERRIDE_TIME", 3.0),
        ] {
            let (out, _) = t.handle(&read(name, -1)).unwrap();
            assert_eq!(value(&out[0]).1, want, "{name}");
        }
        // Unknown: no answer.
        assert!(t.handle(&read("NO_SUCH", -1)).unwrap().0.is_empty());
        assert!(t.handle(&read("", 999)).unwrap().0.is_empty());
        // The list: every parameter once, in index order, with the count.
        let (all, _) = t
            .handle(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            }))
            .unwrap();
        assert_eq!(all.len(), t.len());
        for (k, m) in all.iter().enumerate() {
            let (_, _, i, c, _) = value(m);
            assert_eq!((i as usize, c), (k, n));
        }
        // Set: accepted, answered with the new value.
        let (out, changed) = t.handle(&set("RC2_REVERSED", 1.0)).unwrap();
        assert!(changed);
        assert_eq!(value(&out[0]).1, 1.0);
        assert_eq!(t.get("RC2_REVERSED"), Some(1.0));
        // Refused (out of range, not an integer, read-only): the current value comes back.
        for (name, v, keep) in [
            ("RC2_REVERSED", 2.0, 1.0),
            ("RC2_MIN", 1100.5, 1100.0),
            ("RC2_MAX", 2500.0, 1900.0),
            ("RCMAP_PITCH", 5.0, 2.0),
            ("MAV_GCS_SYSID", 1.0, 255.0),
        ] {
            let (out, changed) = t.handle(&set(name, v)).unwrap();
            assert!(!changed, "{name}");
            assert_eq!(value(&out[0]).1, keep, "{name}");
        }
        assert!(t.handle(&set("NO_SUCH", 1.0)).unwrap().0.is_empty());
        // Not a parameter message.
        assert!(
            t.handle(&MavMessage::HEARTBEAT(
                shearguard_link::dialect::HEARTBEAT_DATA::default()
            ))
            .is_none()
        );
    }
}
