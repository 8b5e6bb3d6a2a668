//! Observation history: the last seconds of a layout's observation stacked into one policy
//! input, so that a feed-forward policy can see how the burst is developing (the rate of the
//! F-factor, of α, of the airspeed) rather than one instant.
//!
//! A policy with history takes `frames` copies of its layout's fields (a *frame*), newest first:
//! the observation now, `stride_s` ago, `2·stride_s` ago, …, `(frames − 1)·stride_s` ago. The
//! stack starts at the escape: at the first decision after the warning every frame is that
//! decision's observation (no pre-warning state enters: the training environment starts the
//! agent at the warning, and the daemon runs the policy only once it has fired), and each
//! decision shifts it by one control period. A stride is therefore a whole number of control
//! periods; a file whose stride is not is refused by whoever runs it at another period.
//!
//! The file records it under [`HISTORY_KEY`] (JSON, [`HistoryMeta`]: version, frames, stride,
//! order, start rule and the per-frame field names), and its `observation_layout` lists every
//! input of the graph: the frame's fields as named by the layout, then the older frames' as
//! `NAME@t-LAGs` ([`stacked_name`]). A file without the key has no history and reads, and flies,
//! exactly as before.

use super::obs::ObsLayout;
use super::policy::PolicyError;
use serde::{Deserialize, Serialize};
use shearguard_core::contract::Observation;
use std::collections::BTreeMap;

/// The metadata key of a policy file's observation history.
pub const HISTORY_KEY: &str = "observation_history";
/// The version of [`HistoryMeta`] this build writes and reads.
pub const HISTORY_VERSION: u32 = 1;
/// The stack's order, as the metadata states it.
pub const HISTORY_ORDER: &str = "newest-first";
/// How the stack starts, as the metadata states it.
pub const HISTORY_START: &str = "every frame the first observation of the escape";
/// The most frames a stack may hold.
pub const MAX_FRAMES: usize = 64;

/// A history that cannot be built or read.
fn bad(field: &str, expected: impl ToString, found: impl ToString) -> PolicyError {
    PolicyError::Layout {
        field: format!("{HISTORY_KEY}.{field}"),
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

/// How many frames, how far apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsHistory {
    /// Frames stacked, the current one included (2..=[`MAX_FRAMES`]).
    pub frames: usize,
    /// Time between successive frames, s (a whole number of control periods).
    pub stride_s: f64,
}

impl ObsHistory {
    /// A history spanning `span_s` (the oldest frame's age) at `stride_s`:
    /// `span_s / stride_s + 1` frames.
    ///
    /// # Errors
    /// [`PolicyError::Layout`] for a non-positive stride or span, a span that is not a whole
    /// number of strides, or too many frames.
    pub fn from_span(span_s: f64, stride_s: f64) -> Result<Self, PolicyError> {
        if !(stride_s > 0.0 && stride_s.is_finite()) {
            return Err(bad("stride_s", "a positive number of seconds", stride_s));
        }
        if !(span_s > 0.0 && span_s.is_finite()) {
            return Err(bad("span_s", "a positive number of seconds", span_s));
        }
        let n = span_s / stride_s;
        if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
            return Err(bad(
                "span_s",
                format!("a whole number of strides of {stride_s} s"),
                format!("{span_s} s"),
            ));
        }
        Self::new(n.round() as usize + 1, stride_s)
    }

    /// `frames` frames `stride_s` apart.
    ///
    /// # Errors
    /// [`PolicyError::Layout`] naming the key and field.
    pub fn new(frames: usize, stride_s: f64) -> Result<Self, PolicyError> {
        if !(2..=MAX_FRAMES).contains(&frames) {
            return Err(bad("frames", format!("2 to {MAX_FRAMES}"), frames));
        }
        if !(stride_s > 0.0 && stride_s.is_finite()) {
            return Err(bad("stride_s", "a positive number of seconds", stride_s));
        }
        Ok(Self { frames, stride_s })
    }

    /// The oldest frame's age, s.
    pub fn span_s(&self) -> f64 {
        (self.frames - 1) as f64 * self.stride_s
    }

    /// Control periods per stride at `control_period_s`.
    ///
    /// # Errors
    /// [`PolicyError::Layout`] naming `observation_history.stride_s` when the stride is not a
    /// whole, positive number of control periods.
    pub fn periods_per_stride(&self, control_period_s: f64) -> Result<usize, PolicyError> {
        let n = self.stride_s / control_period_s;
        let positive = control_period_s > 0.0 && control_period_s.is_finite();
        if !positive || n.round() < 1.0 || (n - n.round()).abs() > 1e-6 * n {
            return Err(bad(
                "stride_s",
                format!("a whole number of control periods of {control_period_s} s"),
                format!("{} s", self.stride_s),
            ));
        }
        Ok(n.round() as usize)
    }
}

/// The name of field `name` in the frame `lag` frames old (`lag` 0: the name itself).
pub fn stacked_name(name: &str, lag: usize, stride_s: f64) -> String {
    if lag == 0 {
        name.to_string()
    } else {
        format!("{name}@t-{:.3}s", lag as f64 * stride_s)
    }
}

/// Every input of a policy with `layout` and `history`, in order: (name, unit).
pub fn input_fields(
    layout: ObsLayout,
    history: Option<&ObsHistory>,
) -> Vec<(String, &'static str)> {
    let Some(h) = history else {
        return layout
            .fields()
            .iter()
            .map(|f| (f.name.to_string(), f.unit))
            .collect();
    };
    (0..h.frames)
        .flat_map(|k| {
            layout
                .fields()
                .iter()
                .map(move |f| (stacked_name(f.name, k, h.stride_s), f.unit))
        })
        .collect()
}

/// The policy's input width.
pub fn input_len(layout: ObsLayout, history: Option<&ObsHistory>) -> usize {
    layout.len() * history.map_or(1, |h| h.frames)
}

/// The [`HISTORY_KEY`] metadata: the history and what a reader needs to rebuild the stack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistoryMeta {
    /// [`HISTORY_VERSION`].
    pub version: u32,
    /// Frames, the current one included.
    pub frames: usize,
    /// Time between frames, s.
    pub stride_s: f64,
    /// The oldest frame's age, s (`(frames − 1) · stride_s`, for readers).
    pub span_s: f64,
    /// [`HISTORY_ORDER`].
    pub order: String,
    /// [`HISTORY_START`].
    pub start: String,
    /// The fields of one frame (the layout's), in order.
    pub frame_fields: Vec<String>,
}

/// The metadata entry (key, JSON value) for `history` over `layout`.
pub fn history_metadata(layout: ObsLayout, history: &ObsHistory) -> (String, String) {
    let m = HistoryMeta {
        version: HISTORY_VERSION,
        frames: history.frames,
        stride_s: history.stride_s,
        span_s: history.span_s(),
        order: HISTORY_ORDER.into(),
        start: HISTORY_START.into(),
        frame_fields: layout.fields().iter().map(|f| f.name.to_string()).collect(),
    };
    (
        HISTORY_KEY.to_string(),
        serde_json::to_string(&m).expect("history serialises"),
    )
}

/// The history a policy's metadata declares for `layout` (`None`: the key is absent, the
/// policy sees one frame as every file before the key did).
///
/// # Errors
/// [`PolicyError::Layout`] naming `observation_history` and the field: unparsable JSON, an
/// unknown version, order or start rule, bad frames or stride, or frame fields that are not
/// the layout's.
pub fn history_of(
    meta: &BTreeMap<String, String>,
    layout: ObsLayout,
) -> Result<Option<ObsHistory>, PolicyError> {
    let Some(text) = meta.get(HISTORY_KEY) else {
        return Ok(None);
    };
    let m: HistoryMeta = serde_json::from_str(text).map_err(|e| PolicyError::Layout {
        field: HISTORY_KEY.into(),
        expected: "a JSON object {version, frames, stride_s, span_s, order, start, frame_fields}"
            .into(),
        found: format!("`{text}` ({e})"),
    })?;
    if m.version != HISTORY_VERSION {
        return Err(bad(
            "version",
            format!("{HISTORY_VERSION} (this build)"),
            m.version,
        ));
    }
    if m.order != HISTORY_ORDER {
        return Err(bad(
            "order",
            format!("`{HISTORY_ORDER}`"),
            format!("`{}`", m.order),
        ));
    }
    if m.start != HISTORY_START {
        return Err(bad(
            "start",
            format!("`{HISTORY_START}`"),
            format!("`{}`", m.start),
        ));
    }
    let h = ObsHistory::new(m.frames, m.stride_s)?;
    if (m.span_s - h.span_s()).abs() > 1e-9 * h.span_s().max(1.0) {
        return Err(bad("span_s", h.span_s(), m.span_s));
    }
    let want: Vec<&str> = layout.fields().iter().map(|f| f.name).collect();
    if m.frame_fields != want {
        return Err(bad(
            "frame_fields",
            format!(
                "the {} layout's {} fields {want:?}",
                layout.name(),
                want.len()
            ),
            format!("{:?}", m.frame_fields),
        ));
    }
    Ok(Some(h))
}

/// The stacked observation a policy with history sees, carried across the decisions of one
/// escape (see the module docs). Without history it is the layout's vector of the latest
/// observation, written exactly as [`ObsLayout::write`] writes it.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsStack {
    layout: ObsLayout,
    history: Option<ObsHistory>,
    /// Control periods per stride.
    every: usize,
    /// The last `(frames − 1)·every + 1` frames, a ring; `head` is the newest.
    ring: Vec<f32>,
    slots: usize,
    head: usize,
    empty: bool,
}

impl ObsStack {
    /// A stack for `layout` and `history` at `control_period_s`.
    ///
    /// # Errors
    /// [`PolicyError::Layout`] naming `observation_history.stride_s` when the stride is not a
    /// whole number of control periods.
    pub fn new(
        layout: ObsLayout,
        history: Option<ObsHistory>,
        control_period_s: f64,
    ) -> Result<Self, PolicyError> {
        let (every, slots) = match &history {
            Some(h) => {
                let every = h.periods_per_stride(control_period_s)?;
                (every, (h.frames - 1) * every + 1)
            }
            None => (1, 1),
        };
        Ok(Self {
            layout,
            history,
            every,
            ring: vec![0.0; slots * layout.len()],
            slots,
            head: 0,
            empty: true,
        })
    }

    /// The history (`None`: one frame).
    pub fn history(&self) -> Option<ObsHistory> {
        self.history
    }

    /// Width of the stacked vector.
    pub fn len(&self) -> usize {
        input_len(self.layout, self.history.as_ref())
    }

    /// Never empty (for clippy's `len_without_is_empty`).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Forget every frame (a new escape).
    pub fn reset(&mut self) {
        self.empty = true;
        self.head = 0;
    }

    /// Add the observation of one decision (one control period after the previous one).
    pub fn push(&mut self, obs: &Observation, reference_heading_rad: f64) {
        let w = self.layout.len();
        let at = if self.empty {
            0
        } else {
            (self.head + 1) % self.slots
        };
        self.layout.write(
            obs,
            reference_heading_rad,
            &mut self.ring[at * w..(at + 1) * w],
        );
        if self.empty {
            // The escape's first frame stands for every older one.
            for s in 1..self.slots {
                self.ring.copy_within(0..w, s * w);
            }
            self.empty = false;
        }
        self.head = at;
    }

    /// Write the stacked vector (newest frame first) into `out` ([`len`](Self::len) long).
    ///
    /// # Panics
    /// If `out` has the wrong length, or nothing has been pushed since the reset.
    pub fn write(&self, out: &mut [f32]) {
        assert_eq!(out.len(), self.len(), "observation buffer length");
        assert!(
            !self.empty,
            "an observation stack written before its first frame"
        );
        let w = self.layout.len();
        let frames = self.history.map_or(1, |h| h.frames);
        for k in 0..frames {
            let s = (self.head + self.slots * frames - k * self.every) % self.slots;
            out[k * w..(k + 1) * w].copy_from_slice(&self.ring[s * w..(s + 1) * w]);
        }
    }
}

#[cfg(test)]
mod tests;
