//! Rendering an SOP as pilot text and TOML: targets, wrapped words, conditions.

use super::*;

/// The SI targets of an action.
pub fn targets_of(a: &Action) -> Vec<(String, f64)> {
    let mut t = Vec::new();
    match a.thrust {
        Thrust::Toga => t.push(("throttle".to_string(), 1.0)),
        Thrust::Reduce => t.push((
            "throttle".to_string(),
            a.thrust_lever_pct.unwrap_or(100.0) / 100.0,
        )),
        Thrust::Hold => {}
    }
    match (a.pitch_target_deg, a.pitch) {
        (Some(p), _) => t.push(("pitch_target_rad".to_string(), p.to_radians())),
        (None, Some(d)) => {
            let r = PILOT_PITCH_RATE_DEGPS.to_radians();
            t.push((
                "pitch_rate_radps".to_string(),
                match d {
                    PitchDirection::Up => r,
                    PitchDirection::Hold => 0.0,
                    PitchDirection::Down => -r,
                },
            ));
        }
        (None, None) => t.push(("pitch_rate_radps".to_string(), 0.0)),
    }
    t
}

pub(super) fn check_conditions(
    c: &Conditions,
    field: &str,
    bad: &dyn Fn(String, String) -> SopError,
) -> Result<(), SopError> {
    for (i, iv) in c.iter() {
        let f = format!("{field}.{}", i.key());
        if iv.above.is_none() && iv.at_most.is_none() {
            return Err(bad(f, "needs `above` or `at_most`".into()));
        }
        for (k, v) in [("above", iv.above), ("at_most", iv.at_most)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(bad(format!("{f}.{k}"), format!("{v} is not finite")));
            }
        }
        if iv.is_empty() {
            return Err(bad(
                f,
                format!(
                    "empty interval ({} < x <= {})",
                    iv.above.unwrap_or(f64::NAN),
                    iv.at_most.unwrap_or(f64::NAN)
                ),
            ));
        }
    }
    Ok(())
}

/// Lines of conditions: `prefix` + as many as fit, then `   AND …` continuation lines.
pub(super) fn push_conditions(out: &mut Vec<String>, prefix: &str, conds: &[String]) {
    let mut line = prefix.to_string();
    let mut first = true;
    for c in conds {
        let sep = if first { "" } else { " AND " };
        if line.len() + sep.len() + c.len() > LINE_LEN && !first {
            out.push(line);
            line = format!("   AND {c}");
        } else {
            line.push_str(sep);
            line.push_str(c);
        }
        first = false;
    }
    // A single condition longer than a line cannot occur (the longest is ~30 characters), but
    // wrap anyway so the bound always holds.
    out.extend(wrap_words(&line));
}

/// Split text at spaces into lines of at most [`LINE_LEN`] characters (ASCII; a word longer than
/// a line is cut).
pub fn wrap_words(text: &str) -> Vec<String> {
    let text: String = text
        .chars()
        .map(|c| if c.is_ascii() { c } else { '?' })
        .collect();
    let mut out = Vec::new();
    let mut line = String::new();
    for w in text.split(' ').filter(|w| !w.is_empty()) {
        let mut w = w.to_string();
        while w.len() > LINE_LEN {
            if !line.is_empty() {
                out.push(std::mem::take(&mut line));
            }
            let rest = w.split_off(LINE_LEN);
            out.push(w);
            w = rest;
        }
        if line.is_empty() {
            line = w;
        } else if line.len() + 1 + w.len() <= LINE_LEN {
            line.push(' ');
            line.push_str(&w);
        } else {
            out.push(std::mem::replace(&mut line, w));
        }
    }
    if !line.is_empty() {
        out.push(line);
    }
    out
}

pub(super) fn tstr(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

pub(super) fn tnum(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

pub(super) fn conditions_toml(c: &Conditions) -> String {
    let parts: Vec<String> = c
        .iter()
        .map(|(i, iv)| {
            let mut b = Vec::new();
            if let Some(a) = iv.above {
                b.push(format!("above = {}", tnum(a)));
            }
            if let Some(m) = iv.at_most {
                b.push(format!("at_most = {}", tnum(m)));
            }
            format!("{} = {{ {} }}", i.key(), b.join(", "))
        })
        .collect();
    if parts.is_empty() {
        "{}".into()
    } else {
        format!("{{ {} }}", parts.join(", "))
    }
}
