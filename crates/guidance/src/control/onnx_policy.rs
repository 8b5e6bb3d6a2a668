//! Learned policies as controllers: [`OnnxPolicy`] runs a policy file in ONNX Runtime (the
//! `onnx:PATH` controller), [`NetPolicy`] runs a [`PolicyNet`] in Rust (for the trainer and
//! tests; no runtime needed). Both hold the trim commands until the windshear warning, then fly
//! the policy's deterministic action at every control step, with the observation built by the
//! policy's layout ([`ObsLayout::write`]) and the episode's initial heading as the reference.
//!
//! A policy whose observation layout (names, units, order) or action layout (names, units, and
//! the bounds of the aircraft's actuator profile) does not match is refused with an error naming
//! the file, the field and both values.

use super::guidance_action::GuidanceLoops;
use crate::format::history::{ObsHistory, ObsStack, history_of, input_fields};
#[cfg(doc)]
use crate::format::obs::{ACTION_FIELDS, GUIDANCE_ACTION_FIELDS};
use crate::format::obs::{ACTION_SPACE_KEY, ActionSpace, ObsLayout, controls_of};
use crate::format::onnx::{
    ActionFieldMeta, ObservationLayoutMeta, action_layout_meta, observation_layout_meta,
    parse_action_layout, parse_observation_layout, read_bytes, read_metadata,
};
use crate::format::policy::{N_ACTIONS, PolicyError, PolicyNet};
use crate::onnx_runtime::PolicySession;
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::ActuatorProfile;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn mismatch(field: String, expected: impl ToString, found: impl ToString) -> PolicyError {
    PolicyError::Layout {
        field,
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

/// Check an `observation_layout` against the built-in layouts (and `expected`, if given);
/// returns the layout. The fields must be the layout's own (a policy without history).
///
/// # Errors
/// [`PolicyError::Layout`] naming the first differing field.
pub fn check_observation_layout(
    meta: &ObservationLayoutMeta,
    expected: Option<ObsLayout>,
) -> Result<ObsLayout, PolicyError> {
    let layout = layout_named(meta, expected)?;
    check_fields(meta, layout, None)?;
    Ok(layout)
}

/// Check a policy's observation inputs: its `observation_layout` against the built-in layouts
/// (and `expected`, if given) and, if its metadata declares one, its `observation_history`
/// ([`history_of`]); the fields must be every stacked input ([`input_fields`]). Returns the
/// layout and the history.
///
/// # Errors
/// [`PolicyError::Layout`] naming the key and the first differing field.
pub fn check_observation_inputs(
    meta: &ObservationLayoutMeta,
    metadata: &BTreeMap<String, String>,
    expected: Option<ObsLayout>,
) -> Result<(ObsLayout, Option<ObsHistory>), PolicyError> {
    let layout = layout_named(meta, expected)?;
    let history = history_of(metadata, layout)?;
    check_fields(meta, layout, history.as_ref())?;
    Ok((layout, history))
}

fn layout_named(
    meta: &ObservationLayoutMeta,
    expected: Option<ObsLayout>,
) -> Result<ObsLayout, PolicyError> {
    let layout = ObsLayout::parse(&meta.layout).map_err(|_| {
        mismatch(
            "observation_layout.layout".into(),
            ObsLayout::ALL.map(ObsLayout::name).join(" or "),
            format!("`{}`", meta.layout),
        )
    })?;
    if let Some(want) = expected
        && want != layout
    {
        return Err(mismatch(
            "observation_layout.layout".into(),
            want.name(),
            layout.name(),
        ));
    }
    Ok(layout)
}

fn check_fields(
    meta: &ObservationLayoutMeta,
    layout: ObsLayout,
    history: Option<&ObsHistory>,
) -> Result<(), PolicyError> {
    let fields = input_fields(layout, history);
    for (i, (name, unit)) in fields.iter().enumerate() {
        let Some(got) = meta.fields.get(i) else {
            return Err(mismatch(
                format!("observation_layout.fields[{i}]"),
                format!("`{name}` ({unit})"),
                "nothing (too few fields)",
            ));
        };
        if &got.name != name {
            return Err(mismatch(
                format!("observation_layout.fields[{i}].name"),
                format!("`{name}`"),
                format!("`{}`", got.name),
            ));
        }
        if got.unit != *unit {
            return Err(mismatch(
                format!("observation_layout.fields[{i}].unit (`{name}`)"),
                format!("`{unit}`"),
                format!("`{}`", got.unit),
            ));
        }
    }
    if meta.fields.len() != fields.len() {
        let with = history.map_or(String::new(), |h| format!(", {} frames", h.frames));
        return Err(mismatch(
            "observation_layout.fields".into(),
            format!("{} fields ({} layout{with})", fields.len(), layout.name()),
            format!("{} fields", meta.fields.len()),
        ));
    }
    Ok(())
}

/// Check an `action_layout`'s names, units and order against the channels of the action space
/// the file's `metadata` declares ([`ActionSpace::of_metadata`]: [`ACTION_FIELDS`] for the
/// surfaces, [`GUIDANCE_ACTION_FIELDS`] for a guidance policy); returns the space and the bounds
/// (low, high).
///
/// # Errors
/// [`PolicyError::Layout`] naming the first differing field (or the `action_space` key).
pub fn check_action_layout(
    meta: &[ActionFieldMeta],
    metadata: &BTreeMap<String, String>,
) -> Result<(ActionSpace, [f32; N_ACTIONS], [f32; N_ACTIONS]), PolicyError> {
    if meta.len() != N_ACTIONS {
        return Err(mismatch(
            "action_layout".into(),
            format!("{N_ACTIONS} channels"),
            format!("{} channels", meta.len()),
        ));
    }
    let space = ActionSpace::of_metadata(metadata, meta[1].low, meta[1].high)
        .map_err(|e| mismatch(ACTION_SPACE_KEY.into(), "`surfaces` or `guidance`", e))?;
    for (i, (got, want)) in meta.iter().zip(space.fields()).enumerate() {
        if got.name != want.name {
            return Err(mismatch(
                format!("action_layout[{i}].name ({} action space)", space.name()),
                format!("`{}`", want.name),
                format!("`{}`", got.name),
            ));
        }
        if got.unit != want.unit {
            return Err(mismatch(
                format!("action_layout[{i}].unit (`{}`)", want.name),
                format!("`{}`", want.unit),
                format!("`{}`", got.unit),
            ));
        }
    }
    Ok((
        space,
        std::array::from_fn(|i| meta[i].low),
        std::array::from_fn(|i| meta[i].high),
    ))
}

/// The policy's action bounds must be its action space's under the actuator profile (the
/// policy maps its canonical action onto them; other limits mean it was trained for other
/// actuators): the profile's own ranges for the surfaces; TOGA alone for a guidance policy's
/// throttle, its pitch range ± 10° about its centre and the stated bank and rudder ranges.
///
/// # Errors
/// [`PolicyError::Layout`] naming the channel, the bound and both values.
pub fn check_bounds(
    space: ActionSpace,
    low: &[f32; N_ACTIONS],
    high: &[f32; N_ACTIONS],
    profile: &ActuatorProfile,
) -> Result<(), PolicyError> {
    let (plo, phi) = space.bounds(profile);
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-6 * b.abs().max(1.0);
    for i in 0..N_ACTIONS {
        for (what, got, want) in [("low", low[i], plo[i]), ("high", high[i], phi[i])] {
            if !close(got, want) {
                return Err(mismatch(
                    format!(
                        "action_layout[{i}].{what} (`{}`; actuator profile `{}`)",
                        space.fields()[i].name,
                        profile.name
                    ),
                    want,
                    got,
                ));
            }
        }
    }
    Ok(())
}

/// What both policy controllers share: the layout and history, the bounds, the episode, the
/// observation stack of the current escape and the buffer.
#[derive(Debug, Clone)]
struct Core {
    label: String,
    layout: ObsLayout,
    history: Option<ObsHistory>,
    space: ActionSpace,
    low: [f32; N_ACTIONS],
    high: [f32; N_ACTIONS],
    ctx: Option<EpisodeContext>,
    /// The loops under a guidance-space policy.
    loops: GuidanceLoops,
    stack: Option<ObsStack>,
    /// The warning the stack belongs to (a new warning starts a new stack).
    since_s: Option<f64>,
    obs: Vec<f32>,
}

impl Core {
    fn new(
        label: String,
        layout: ObsLayout,
        history: Option<ObsHistory>,
        space: ActionSpace,
        low: [f32; N_ACTIONS],
        high: [f32; N_ACTIONS],
    ) -> Self {
        Self {
            label,
            layout,
            history,
            space,
            low,
            high,
            ctx: None,
            loops: GuidanceLoops::for_space(space),
            stack: None,
            since_s: None,
            obs: vec![0.0; crate::format::history::input_len(layout, history.as_ref())],
        }
    }

    /// The stride against a control period (`Ok` without history).
    fn check_period(&self, control_period_s: f64) -> Result<(), PolicyError> {
        ObsStack::new(self.layout, self.history, control_period_s).map(drop)
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        // The trait's reset cannot fail; `build_for` checks the profile and the control period
        // before an episode (the daemon at load), so reaching this is a caller that skipped the
        // check (a campaign reports it per case).
        if let Err(e) = check_bounds(self.space, &self.low, &self.high, &ctx.profile) {
            panic!("{}: {e}", self.label);
        }
        match ObsStack::new(self.layout, self.history, ctx.control_period_s) {
            Ok(s) => self.stack = Some(s),
            Err(e) => panic!("{}: {e}", self.label),
        }
        self.since_s = None;
        self.loops.reset();
        self.ctx = Some(ctx.clone());
    }

    /// The controls for the physical action `a` of the escape in progress: the surfaces
    /// themselves, or a guidance policy's references through its loops.
    fn controls(&mut self, i: &ControlInput, a: &[f32; N_ACTIONS]) -> Controls {
        match self.space {
            ActionSpace::Surfaces => controls_of(a),
            ActionSpace::Guidance { .. } => {
                let ctx = self.ctx.as_ref().expect("reset before command");
                let since = self.since_s.expect("an escape in progress");
                self.loops.controls(&i.obs, a, ctx, since)
            }
        }
    }

    /// A guidance space's pitch reference in this escape (`None`: the surface space, which
    /// commands the elevator without one, or no escape).
    fn pitch_reference_rad(&self) -> Option<f64> {
        match self.space {
            ActionSpace::Surfaces => None,
            ActionSpace::Guidance { .. } => self.since_s.and(self.loops.pitch_reference_rad()),
        }
    }

    /// The observation vector (the stack of this escape's decisions), or the trim commands
    /// before the warning. One call is one control period.
    fn observe(&mut self, i: &ControlInput) -> Result<&[f32], Controls> {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let stack = self.stack.as_mut().expect("reset before command");
        let Some(since) = i.warning_since_s else {
            self.since_s = None;
            return Err(ctx.trim);
        };
        if self.since_s != Some(since) {
            stack.reset();
            self.loops.reset();
            self.since_s = Some(since);
        }
        stack.push(&i.obs, ctx.initial_heading_rad);
        stack.write(&mut self.obs);
        Ok(&self.obs)
    }
}

/// A policy file in ONNX Runtime (the `onnx:PATH` controller).
#[derive(Debug)]
pub struct OnnxPolicy {
    path: PathBuf,
    core: Core,
    session: PolicySession,
}

impl OnnxPolicy {
    /// Load a policy file: check its metadata (observation layout against `expected_layout`
    /// or, if `None`, against the layout it names; action layout) and open an ONNX Runtime
    /// session (the graph must take `obs` float32 [batch, n_obs] and give `action` [batch, 4]).
    ///
    /// # Errors
    /// [`PolicyError::File`] naming the file (layout mismatch, unreadable, not a model, no
    /// runtime).
    pub fn load(path: &Path, expected_layout: Option<ObsLayout>) -> Result<Self, PolicyError> {
        let bytes = read_bytes(path)?;
        let in_file = |e: PolicyError| e.in_file(path);
        let meta = read_metadata(&bytes).map_err(in_file)?;
        let (layout, history) = parse_observation_layout(&meta)
            .and_then(|m| check_observation_inputs(&m, &meta, expected_layout))
            .map_err(in_file)?;
        let (space, low, high) = parse_action_layout(&meta)
            .and_then(|m| check_action_layout(&m, &meta))
            .map_err(in_file)?;
        let width = crate::format::history::input_len(layout, history.as_ref());
        let session = PolicySession::from_bytes(&bytes, width).map_err(in_file)?;
        Ok(Self {
            path: path.to_path_buf(),
            core: Core::new(
                format!("onnx:{}", path.display()),
                layout,
                history,
                space,
                low,
                high,
            ),
            session,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The observation layout.
    pub fn layout(&self) -> ObsLayout {
        self.core.layout
    }

    /// What the policy's outputs command.
    pub fn action_space(&self) -> ActionSpace {
        self.core.space
    }

    /// The observation history (`None`: one frame).
    pub fn history(&self) -> Option<ObsHistory> {
        self.core.history
    }

    /// Check the policy's action bounds against an actuator profile.
    ///
    /// # Errors
    /// [`PolicyError::File`] naming the file, the channel and both values.
    pub fn check_profile(&self, profile: &ActuatorProfile) -> Result<(), PolicyError> {
        check_bounds(self.core.space, &self.core.low, &self.core.high, profile)
            .map_err(|e| e.in_file(&self.path))
    }

    /// Check the history's stride against the control period the policy will be run at (a
    /// whole number of periods; always `Ok` without history).
    ///
    /// # Errors
    /// [`PolicyError::File`] naming the file and `observation_history.stride_s`.
    pub fn check_period(&self, control_period_s: f64) -> Result<(), PolicyError> {
        self.core
            .check_period(control_period_s)
            .map_err(|e| e.in_file(&self.path))
    }

    /// The physical action for one observation vector.
    ///
    /// # Errors
    /// [`PolicyError::Runtime`].
    pub fn action(&mut self, obs: &[f32]) -> Result<[f32; N_ACTIONS], PolicyError> {
        Ok(self.session.run(obs, 1)?[0])
    }
}

impl Controller for OnnxPolicy {
    fn name(&self) -> String {
        self.core.label.clone()
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.core.reset(ctx);
    }

    fn pitch_reference_rad(&self) -> Option<f64> {
        self.core.pitch_reference_rad()
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let obs = match self.core.observe(i) {
            Ok(o) => o,
            Err(trim) => return trim,
        };
        match self.session.run(obs, 1) {
            Ok(a) => self.core.controls(i, &a[0]),
            // The signature was checked at load; a failure here is the runtime's own.
            Err(e) => panic!("{}: {e}", self.path.display()),
        }
    }
}

/// A [`PolicyNet`] as a controller, in Rust (no ONNX Runtime).
#[derive(Debug, Clone)]
pub struct NetPolicy {
    net: PolicyNet,
    core: Core,
}

impl NetPolicy {
    /// Wrap a network after checking its layouts and history (against `expected_layout` if
    /// given).
    ///
    /// # Errors
    /// [`PolicyError::Invalid`] for a malformed network, [`PolicyError::Layout`] naming the
    /// first differing field.
    pub fn new(net: PolicyNet, expected_layout: Option<ObsLayout>) -> Result<Self, PolicyError> {
        net.validate()?;
        let (layout, history) = check_observation_inputs(
            &observation_layout_meta(&net),
            &net.metadata,
            expected_layout,
        )?;
        let (space, _, _) = check_action_layout(&action_layout_meta(&net), &net.metadata)?;
        let label = match net.metadata.get("algorithm") {
            Some(a) if !a.is_empty() => format!("policy:{a}"),
            _ => "policy".to_string(),
        };
        let core = Core::new(
            label,
            layout,
            history,
            space,
            net.action_low,
            net.action_high,
        );
        Ok(Self { net, core })
    }

    /// Load a policy file into Rust (the graph must be the one shearguard writes).
    ///
    /// # Errors
    /// [`PolicyError::File`] naming the file.
    pub fn load(path: &Path, expected_layout: Option<ObsLayout>) -> Result<Self, PolicyError> {
        let net = crate::format::onnx::read_onnx(path)?;
        let mut p = Self::new(net, expected_layout).map_err(|e| e.in_file(path))?;
        p.core.label = format!("onnx:{}", path.display());
        Ok(p)
    }

    /// The name in tables and legends.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.core.label = label.into();
        self
    }

    /// The network.
    pub fn net(&self) -> &PolicyNet {
        &self.net
    }

    /// The observation layout.
    pub fn layout(&self) -> ObsLayout {
        self.core.layout
    }

    /// What the policy's outputs command.
    pub fn action_space(&self) -> ActionSpace {
        self.core.space
    }

    /// The observation history (`None`: one frame).
    pub fn history(&self) -> Option<ObsHistory> {
        self.core.history
    }

    /// Check the network's action bounds against an actuator profile.
    ///
    /// # Errors
    /// [`PolicyError::Layout`] naming the channel and both values.
    pub fn check_profile(&self, profile: &ActuatorProfile) -> Result<(), PolicyError> {
        check_bounds(
            self.core.space,
            &self.net.action_low,
            &self.net.action_high,
            profile,
        )
    }

    /// Check the history's stride against a control period (see [`OnnxPolicy::check_period`]).
    ///
    /// # Errors
    /// [`PolicyError::Layout`] naming `observation_history.stride_s`.
    pub fn check_period(&self, control_period_s: f64) -> Result<(), PolicyError> {
        self.core.check_period(control_period_s)
    }
}

impl Controller for NetPolicy {
    fn name(&self) -> String {
        self.core.label.clone()
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.core.reset(ctx);
    }

    fn pitch_reference_rad(&self) -> Option<f64> {
        self.core.pitch_reference_rad()
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        match self.core.observe(i) {
            Ok(obs) => {
                let a = self.net.forward(obs);
                self.core.controls(i, &a)
            }
            Err(trim) => trim,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::obs::action_bounds;
    use crate::format::policy::RandomSpec;
    use shearguard_core::sim::aircraft::Aircraft;

    fn profile() -> ActuatorProfile {
        Aircraft::b737_800("paper").unwrap().profile
    }

    fn net(layout: ObsLayout, seed: u64) -> PolicyNet {
        let (lo, hi) = action_bounds(&profile());
        PolicyNet::random(
            &RandomSpec {
                layout: layout.name().into(),
                obs_names: layout.fields().iter().map(|f| f.name.into()).collect(),
                obs_units: layout.fields().iter().map(|f| f.unit.into()).collect(),
                hidden: vec![8],
                action_low: lo,
                action_high: hi,
            },
            seed,
        )
    }

    #[test]
    fn layout_mismatches_name_the_field() {
        let good = observation_layout_meta(&net(ObsLayout::Instruments, 1));
        assert_eq!(
            check_observation_layout(&good, None).unwrap(),
            ObsLayout::Instruments
        );
        let e = check_observation_layout(&good, Some(ObsLayout::Paper))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("observation_layout.layout") && e.contains("paper"),
            "{e}"
        );
        let mut m = good.clone();
        m.fields[7].unit = "deg".into();
        let e = check_observation_layout(&m, None).unwrap_err().to_string();
        assert!(
            e.contains("fields[7].unit") && e.contains("`deg`") && e.contains("`rad`"),
            "{e}"
        );
        let mut m = good.clone();
        m.fields.swap(0, 1);
        let e = check_observation_layout(&m, None).unwrap_err().to_string();
        assert!(
            e.contains("fields[0].name") && e.contains("height_m"),
            "{e}"
        );
        let mut m = good.clone();
        m.fields.pop();
        let e = check_observation_layout(&m, None).unwrap_err().to_string();
        assert!(e.contains("fields[15]"), "{e}");
        let mut m = good;
        m.layout = "pixels".into();
        assert!(
            check_observation_layout(&m, None)
                .unwrap_err()
                .to_string()
                .contains("`pixels`")
        );
    }

    #[test]
    fn action_layout_and_bounds_are_checked() {
        let n = net(ObsLayout::Paper, 2);
        let mut a = action_layout_meta(&n);
        let s = ActionSpace::Surfaces;
        assert_eq!(check_action_layout(&a, &n.metadata).unwrap().0, s);
        a.swap(2, 3);
        let e = check_action_layout(&a, &n.metadata)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("action_layout[2].name") && e.contains("aileron_rad"),
            "{e}"
        );
        let mut p = profile();
        assert!(check_bounds(s, &n.action_low, &n.action_high, &p).is_ok());
        p.elevator.max_rad *= 0.5;
        let e = check_bounds(s, &n.action_low, &n.action_high, &p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("action_layout[1].high") && e.contains("elevator_rad"),
            "{e}"
        );
    }

    #[test]
    fn a_guidance_files_space_names_and_bounds_are_checked() {
        let g = ActionSpace::parse("guidance:6").unwrap();
        let (lo, hi) = g.bounds(&profile());
        assert_eq!((lo[0], hi[0]), (1.0, 1.0), "TOGA alone");
        assert!((f64::from(lo[1]) - (-4f64).to_radians()).abs() < 1e-7);
        assert!((f64::from(hi[1]) - 16f64.to_radians()).abs() < 1e-7);
        let mut n = net(ObsLayout::Paper, 4);
        (n.action_low, n.action_high) = (lo, hi);
        // Guidance bounds under the surfaces' names: refused by the bounds (no space key).
        let (s, _, _) = check_action_layout(&action_layout_meta(&n), &n.metadata).unwrap();
        assert_eq!(s, ActionSpace::Surfaces);
        assert!(
            n.validate().is_err(),
            "a fixed throttle only in guidance space"
        );
        n.metadata
            .insert(ACTION_SPACE_KEY.into(), "guidance".into());
        n.validate().unwrap();
        let a = action_layout_meta(&n);
        assert_eq!(a[1].name, "pitch_reference_rad");
        let (s, _, _) = check_action_layout(&a, &n.metadata).unwrap();
        assert!(
            matches!(s, ActionSpace::Guidance { pitch_centre_rad, shaker_cap: false, .. } if (pitch_centre_rad - 6f64.to_radians()).abs() < 1e-7)
        );
        assert!(check_bounds(s, &n.action_low, &n.action_high, &profile()).is_ok());
        // A wider pitch range than ± 10° is another action space.
        let mut wide = n.clone();
        wide.action_high[1] += 0.1;
        wide.action_low[1] -= 0.1;
        let e = check_bounds(s, &wide.action_low, &wide.action_high, &profile())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("action_layout[1].low") && e.contains("pitch_reference_rad"),
            "{e}"
        );
        // A throttle below TOGA is refused by name.
        let mut weak = n.clone();
        weak.action_low[0] = 0.5;
        let e = check_bounds(s, &weak.action_low, &weak.action_high, &profile())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("action_layout[0].low") && e.contains("throttle"),
            "{e}"
        );
        // Surfaces' names under the guidance key; an unknown space.
        let mut m = n.metadata.clone();
        let e = check_action_layout(&action_layout_meta(&net(ObsLayout::Paper, 4)), &m)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("action_layout[1].name") && e.contains("pitch_reference_rad"),
            "{e}"
        );
        m.insert(ACTION_SPACE_KEY.into(), "joystick".into());
        let e = check_action_layout(&a, &m).unwrap_err().to_string();
        assert!(
            e.contains(ACTION_SPACE_KEY) && e.contains("`joystick`"),
            "{e}"
        );
        for bad in [
            "guidance",
            "guidance:x",
            "guidance:20",
            "guidance:-1",
            "elevator",
        ] {
            assert!(ActionSpace::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn net_policy_holds_trim_then_flies_the_net() {
        let n = net(ObsLayout::Instruments, 3);
        let mut c = NetPolicy::new(n.clone(), Some(ObsLayout::Instruments)).unwrap();
        assert!(NetPolicy::new(n.clone(), Some(ObsLayout::Paper)).is_err());
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let ctx = crate::episode::context(&sc, 0);
        c.reset(&ctx);
        let wind = sc.wind_field(None);
        let snap = sc.simulator(&wind).snapshot(&wind);
        let obs = shearguard_core::contract::Observation::from_snapshot(&snap);
        let before = c.command(&ControlInput {
            obs,
            warning_since_s: None,
        });
        assert_eq!(before, ctx.trim);
        let after = c.command(&ControlInput {
            obs,
            warning_since_s: Some(0.0),
        });
        let mut v = vec![0.0; 16];
        ObsLayout::Instruments.write(&obs, ctx.initial_heading_rad, &mut v);
        assert_eq!(after, controls_of(&n.forward(&v)));
    }

    /// The loops under a guidance-space file (`super::super::guidance_action`) against the law.
    mod guidance_loops {
        use crate::control::onnx_policy::NetPolicy;
        use crate::episode::{WarningMode, fly};
        use crate::format::obs::{ACTION_SPACE_KEY, ActionSpace, ObsLayout};
        use crate::format::policy::random_for_layout;
        use shearguard_core::scenario;

        /// A guidance-space network centred on `centre_deg` whose output layer is zero (its output
        /// is the centre of every range) and the same with the pitch output at `canonical`.
        fn constant_net(centre_deg: f64, canonical: f32) -> crate::format::policy::PolicyNet {
            let space = ActionSpace::parse(&format!("guidance:{centre_deg}")).unwrap();
            let profile = shearguard_core::sim::aircraft::Aircraft::b737_800("paper")
                .unwrap()
                .profile;
            let (lo, hi) = space.bounds(&profile);
            let mut n = random_for_layout(ObsLayout::Instruments, &[8], lo, hi, 5);
            n.metadata.insert(ACTION_SPACE_KEY.into(), space.name());
            n.output.weight.iter_mut().for_each(|w| *w = 0.0);
            n.output.bias.iter_mut().for_each(|b| *b = 0.0);
            n.output.bias[1] = canonical;
            n
        }

        #[test]
        fn a_constant_pitch_output_flies_exactly_the_constant_pitch_law() {
            // The independent reference is `toga-pitch:DEG` (scripted.rs): its own ramp from the
            // attitude at the warning, the same pitch hold, wings level and yaw damper.
            for name in ["paper-nominal", "paper-severe"] {
                let sc = scenario::load(name).unwrap();
                for (centre, canonical, law) in
                    [(6.0, 0.0, 6.0), (6.0, 0.5, 11.0), (8.0, -0.2, 6.0)]
                {
                    let mut p = NetPolicy::new(constant_net(centre, canonical), None).unwrap();
                    let mut l = crate::control::build(&format!("toga-pitch:{law}")).unwrap();
                    let a = fly(&sc, &mut p, WarningMode::Fixed, None);
                    let b = fly(&sc, l.as_mut(), WarningMode::Fixed, None);
                    assert_eq!(
                        a.episode.outcome, b.episode.outcome,
                        "{name} {centre} {canonical}"
                    );
                    assert_eq!(a.episode.rows.len(), b.episode.rows.len());
                    let worst = a.episode.max_height_difference_m(&b.episode);
                    // f32 references (≤ 1e-7 rad from the law's f64 ones) over a 40 s flight.
                    assert!(worst < 1e-3, "{name} {centre} {canonical}: {worst} m apart");
                    let ma = a.episode.metrics.min_height_m;
                    assert!((ma - b.episode.metrics.min_height_m).abs() < 1e-3);
                }
            }
        }

        /// The speed protection (`…:speed-R`) against the same network without it: a network
        /// that asks for 16° of pitch through paper-severe (warned 500 m up) trades 26 m/s of
        /// airspeed away; with the floor at 0.9 × the warning airspeed at every height it keeps
        /// 5 m/s more and pays for it in height (the floor cannot be held in this burst: the
        /// protection pitches down for as long as the airspeed is under it, which is why the
        /// shipped space fades it out towards the ground). With a schedule above the flight
        /// (LO at 1,000 m) it does nothing: the flight is the unprotected one, bit for bit.
        #[test]
        fn the_speed_floor_keeps_the_airspeed_the_network_would_trade() {
            let sc = scenario::load("paper-severe").unwrap();
            let fly_with = |space: &str| {
                let mut n = constant_net(6.0, 1.0);
                n.metadata.insert(ACTION_SPACE_KEY.into(), space.into());
                let mut p = NetPolicy::new(n, None).unwrap();
                let f = fly(&sc, &mut p, WarningMode::Fixed, None);
                let w = f.warning_s.expect("the paper's fixed warning");
                let v_min = f
                    .episode
                    .rows
                    .iter()
                    .filter(|r| r.snapshot.t_s >= w)
                    .map(|r| r.snapshot.airspeed_mps)
                    .fold(f64::INFINITY, f64::min);
                (v_min, f.episode.metrics.min_height_m, f.episode.rows.len())
            };
            let (bare_v, bare_h, bare_n) = fly_with("guidance");
            let (floor_v, floor_h, _) = fly_with("guidance:speed-0.9");
            assert!(floor_v > bare_v + 5.0, "{floor_v} vs {bare_v} m/s");
            assert!(floor_h < bare_h - 100.0, "{floor_h} vs {bare_h} m");
            let (above_v, above_h, above_n) = fly_with("guidance:speed-0.9@1000-2000");
            assert_eq!((above_v, above_h, above_n), (bare_v, bare_h, bare_n));
        }

        #[test]
        fn the_throttle_is_toga_and_a_bank_output_banks() {
            let sc = scenario::load("paper-nominal").unwrap();
            let mut n = constant_net(6.0, 0.0);
            n.output.bias[3] = 1.0; // the largest bank reference, 15° right
            let mut p = NetPolicy::new(n, None).unwrap();
            let f = fly(&sc, &mut p, WarningMode::Fixed, None);
            let w = f.warning_s.expect("the paper's fixed warning");
            let after: Vec<_> = f
                .episode
                .rows
                .iter()
                .filter(|r| r.snapshot.t_s > w + 0.05)
                .collect();
            assert!(after.iter().all(|r| r.snapshot.commands.throttle == 1.0));
            let late = after.iter().find(|r| r.snapshot.t_s > w + 10.0).unwrap();
            let bank = late.snapshot.euler.roll_rad.to_degrees();
            // The laws' roll loop is P-D without an integral: it settles a little short of the
            // reference against the spiral and the yaw damper (12.9° here).
            assert!((11.0..=15.5).contains(&bank), "bank {bank}° after 10 s");
        }
    }
}
