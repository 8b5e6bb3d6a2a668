//! Controllers: the baselines — scripted controls, the PID autopilot of the paper, the
//! FAA/Boeing recovery procedure and a human-pilot model — and the controllers that fly a file
//! or an optimisation: the ONNX policy ([`onnx_policy`], over [`crate::format`] and
//! [`crate::onnx_runtime`]), the SOP follower ([`sop`], over [`crate::format::sop`]) and the
//! optimal bound ([`optimal`], over [`crate::episode`] and [`crate::optimize`]), and the expert
//! escape guidance laws of the literature ([`laws`]: maximum α, gamma and simplified gamma
//! guidance, altitude guidance, Zhao & Bryson's velocity hold; constant pitch is
//! `toga-pitch:DEG` of [`scripted`]). They all
//! implement the [`Controller`] contract of [`shearguard_core::contract`]. [`build`]
//! turns a `NAME[:ARGS]` spec into a controller, so the campaign and the CLI never name concrete
//! types: this module is the lowest that sees every controller.

pub mod guidance_action;
pub mod laws;
pub mod onnx_policy;
#[cfg(feature = "bound")]
pub mod optimal;
pub mod pid;
pub mod pilot;
pub mod procedure;
pub mod rta;
pub mod scripted;
pub mod sop;

use shearguard_core::contract::Controller;

/// A controller spec that cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// Unknown controller name.
    #[error("unknown controller `{name}` (known: {known})")]
    Unknown {
        /// Name asked for.
        name: String,
        /// Known names.
        known: String,
    },
    /// Bad arguments.
    #[error("controller `{spec}`: {reason}")]
    Args {
        /// The spec.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

/// A factory for controllers that need more than a spec (e.g. the optimal bound, which needs
/// the scenario's wind): consulted by [`build_with`] before the built-in names.
pub type ExtraFactory<'a> =
    &'a dyn Fn(&str, &str) -> Option<Result<Box<dyn Controller>, ControllerError>>;

/// The built-in controller names and their arguments.
pub const KNOWN: &str = "hold, toga-pitch:DEG[:RATE_DEGPS] (constant pitch), alpha-hold:MARGIN_DEG, gamma:GAMMA_REF_DEG:C, sgg:K, altitude:DH_M[:K_PER_S], zhao-bryson:VS_MPS[:VMIN_RATIO] (the expert guidance laws, see control::laws), guided:DEG[:shaker[-M[@LO-HI]]][:speed-R[@LO-HI]] (constant pitch through a guidance space's loops: its pitch cap and speed protection), pid[:PITCH_DEG], procedure, pilot[:SEED], onnx:PATH (a policy file, bounded by the run-time assurance monitor with the file's training envelope), onnx-bare:PATH (the policy file without the monitor), rta:SPEC (SPEC bounded by the monitor), sop:PATH[:DELAY_S] (an SOP file, reaction delay), optimal[:EVALUATIONS] (needs the scenario)";

/// The bare policy's name: `onnx-bare:PATH` is the policy file without the run-time assurance
/// monitor (what `onnx:PATH` was before the monitor; `--rta off`).
pub const BARE_ONNX: &str = "onnx-bare";

/// `spec` with the run-time assurance monitor on (unchanged) or off: `onnx:PATH` becomes
/// `onnx-bare:PATH` and `rta:SPEC` becomes SPEC (itself with the monitor off); other specs are
/// unchanged (they are not monitored unless asked).
pub fn with_rta(spec: &str, mode: rta::RtaMode) -> String {
    if mode == rta::RtaMode::On {
        return spec.to_string();
    }
    if let Some(inner) = spec.strip_prefix("rta:") {
        return with_rta(inner, mode);
    }
    match spec.strip_prefix("onnx:") {
        Some(path) => format!("{BARE_ONNX}:{path}"),
        None => spec.to_string(),
    }
}

/// Build a controller for flying `scenario`: the built-in names of [`build`], plus those that
/// need the scenario itself (the optimal bound, which optimises against the known wind).
///
/// # Errors
/// [`ControllerError`] naming the spec.
pub fn build_for(
    spec: &str,
    scenario: &shearguard_core::scenario::Scenario,
) -> Result<Box<dyn Controller>, ControllerError> {
    build_with(spec, &|name, args| {
        if name == BARE_ONNX && !args.is_empty() {
            // As `build_with`'s, plus the policy's action bounds against this aircraft.
            return Some(
                onnx_policy::OnnxPolicy::load(std::path::Path::new(args), None)
                    .and_then(|p| p.check_profile(&scenario.aircraft.profile).map(|_| p))
                    .and_then(|p| p.check_period(scenario.control_period_s).map(|_| p))
                    .map(|p| Box::new(p) as Box<dyn Controller>)
                    .map_err(|e| onnx_error(spec, e)),
            );
        }
        (name == "optimal").then(|| optimal_for(spec, args, scenario))
    })
}

/// `optimal[:EVALUATIONS]`: the optimal bound for `scenario`.
#[cfg(feature = "bound")]
fn optimal_for(
    spec: &str,
    args: &str,
    scenario: &shearguard_core::scenario::Scenario,
) -> Result<Box<dyn Controller>, ControllerError> {
    let mut o = optimal::OptimalOptions::default();
    if !args.is_empty() {
        o.evaluations = args
            .parse::<usize>()
            .ok()
            .filter(|&n| n >= 10)
            .ok_or_else(|| ControllerError::Args {
                spec: spec.to_string(),
                reason: format!("evaluations `{args}` must be an integer ≥ 10"),
            })?;
    }
    Ok(Box::new(optimal::OptimalBound::new(scenario.clone(), o)))
}

/// Without the `bound` feature (the onboard build) there is no optimal bound.
#[cfg(not(feature = "bound"))]
fn optimal_for(
    spec: &str,
    _args: &str,
    _scenario: &shearguard_core::scenario::Scenario,
) -> Result<Box<dyn Controller>, ControllerError> {
    Err(ControllerError::Args {
        spec: spec.to_string(),
        reason: "this build has no optimal bound (shearguard-guidance's `bound` feature)".into(),
    })
}

/// Build a controller from `NAME[:ARGS]` (see [`KNOWN`]).
///
/// # Errors
/// [`ControllerError`] naming the spec.
pub fn build(spec: &str) -> Result<Box<dyn Controller>, ControllerError> {
    build_with(spec, &|_, _| None)
}

/// As [`build`], consulting `extra(name, args)` first.
///
/// # Errors
/// [`ControllerError`] naming the spec.
pub fn build_with(spec: &str, extra: ExtraFactory) -> Result<Box<dyn Controller>, ControllerError> {
    build_checked(spec, extra, false)
}

/// Refuse to fly the policy file at `path` without the monitor when its metadata says that
/// thrust is the monitor's rule's ([`rta::ThrustAuthority::Rule`]): its throttle output was never
/// flown in the warning in training.
///
/// # Errors
/// [`ControllerError::Args`] naming `spec`, the file and the metadata key.
pub fn refuse_bare_rule_thrust(spec: &str, path: &std::path::Path) -> Result<(), ControllerError> {
    let net = crate::format::onnx::read_onnx(path).map_err(|e| onnx_error(spec, e))?;
    let bad = |reason: String| ControllerError::Args {
        spec: spec.to_string(),
        reason: format!("{}: {reason}", path.display()),
    };
    match rta::thrust_authority_of(&net.metadata).map_err(bad)? {
        Some(rta::ThrustAuthority::Rule) => Err(bad(format!(
            "metadata `{}` = `rule`: the run-time assurance monitor's thrust rule commands thrust \
             in the warning (the policy's throttle output was overridden in training), so it is not \
             flown without the monitor; fly it as `onnx:{}` (`--rta on`)",
            rta::THRUST_AUTHORITY_KEY,
            path.display()
        ))),
        _ => Ok(()),
    }
}

/// As [`build_with`]; `monitored`: `spec` is the inner controller of the run-time assurance
/// monitor (a bare policy whose thrust is the rule's is then allowed).
fn build_checked(
    spec: &str,
    extra: ExtraFactory,
    monitored: bool,
) -> Result<Box<dyn Controller>, ControllerError> {
    let (name, args) = spec.split_once(':').unwrap_or((spec, ""));
    if name == BARE_ONNX && !args.is_empty() && !monitored {
        refuse_bare_rule_thrust(spec, std::path::Path::new(args))?;
    }
    if name == "rta" {
        return rta_for(spec, args, extra);
    }
    if name == "onnx" {
        // The policy is monitored by default: `onnx:PATH` is `rta:onnx-bare:PATH`.
        if args.is_empty() {
            return Err(ControllerError::Args {
                spec: spec.to_string(),
                reason: "needs the policy file: onnx:PATH".into(),
            });
        }
        return rta_for(spec, &format!("{BARE_ONNX}:{args}"), extra);
    }
    if let Some(c) = extra(name, args) {
        return c;
    }
    if let Some(c) = laws::build(name, args, spec) {
        return c;
    }
    let bad = |reason: String| ControllerError::Args {
        spec: spec.to_string(),
        reason,
    };
    let num = |s: &str, what: &str| {
        s.parse::<f64>()
            .map_err(|_| bad(format!("{what} `{s}` is not a number")))
    };
    match name {
        "hold" | "toga-pitch" => {
            let script = scripted::Script::parse(spec).map_err(bad)?;
            Ok(Box::new(scripted::ScriptedController::new(script)))
        }
        "pid" => {
            let mut p = pid::Pid::default();
            if !args.is_empty() {
                let deg = num(args, "pitch target (deg)")?;
                if !(0.0..=25.0).contains(&deg) {
                    return Err(bad(format!("pitch target {deg} deg outside 0..25")));
                }
                p.gains.pitch_target_rad = deg.to_radians();
            }
            Ok(Box::new(p))
        }
        "procedure" if args.is_empty() => Ok(Box::new(procedure::RecoveryProcedure::default())),
        "pilot" => {
            let mut p = pilot::PilotModel::default();
            if !args.is_empty() {
                p.seed_offset = args
                    .parse::<u64>()
                    .map_err(|_| bad(format!("seed `{args}` is not an integer")))?;
            }
            Ok(Box::new(p))
        }
        BARE_ONNX => {
            if args.is_empty() {
                return Err(bad(format!("needs the policy file: {BARE_ONNX}:PATH")));
            }
            let p = onnx_policy::OnnxPolicy::load(std::path::Path::new(args), None)
                .map_err(|e| onnx_error(spec, e))?;
            Ok(Box::new(p))
        }
        "sop" => Ok(Box::new(sop::from_args(args).map_err(bad)?)),
        guidance_action::GUIDED_NAME => Ok(Box::new(
            guidance_action::GuidedPitch::parse(args).map_err(bad)?,
        )),
        _ => Err(ControllerError::Unknown {
            name: spec.to_string(),
            known: KNOWN.to_string(),
        }),
    }
}

/// `rta:SPEC`: the controller SPEC under [`rta::Rta`]; for a policy file, with the
/// envelope it declares (`observation_envelope`) or, for files without one, the fallback from
/// its normalisation statistics (mean ± 5σ).
fn rta_for(
    spec: &str,
    inner_spec: &str,
    extra: ExtraFactory,
) -> Result<Box<dyn Controller>, ControllerError> {
    use rta::{Rta, RtaMode};
    if inner_spec.is_empty() {
        return Err(ControllerError::Args {
            spec: spec.to_string(),
            reason: "needs the controller it bounds: rta:SPEC".into(),
        });
    }
    // A policy is bounded once: `rta:onnx:PATH` is `onnx:PATH`.
    let bare;
    let inner_spec = match inner_spec.strip_prefix("onnx:") {
        Some(path) => {
            bare = format!("{BARE_ONNX}:{path}");
            bare.as_str()
        }
        None => inner_spec,
    };
    let inner = build_checked(inner_spec, extra, true)?;
    let mut rta = Rta::new(inner, RtaMode::On).named(spec);
    if let Some(path) = inner_spec.strip_prefix(&format!("{BARE_ONNX}:")) {
        let path = std::path::Path::new(path);
        let net = crate::format::onnx::read_onnx(path).map_err(|e| onnx_error(spec, e))?;
        rta = with_declared_recovery(
            rta.with_envelope(policy_envelope(spec, path)?)
                .with_thrust_rule_height(rta::thrust_rule_height_of(&net.metadata)),
            spec,
            path,
            &net.metadata,
        )?;
    }
    Ok(Box::new(rta))
}

/// `rta` with the recovery function the policy file at `path` declares
/// ([`rta::RECOVERY_KEY`]; unchanged, the procedure, when the key is absent).
///
/// # Errors
/// [`ControllerError::Args`] naming `spec`, the file and the key: a controller that may not
/// recover ([`rta::RECOVERY_SPECS`]) or whose gains are bad.
fn with_declared_recovery(
    rta: rta::Rta,
    spec: &str,
    path: &std::path::Path,
    metadata: &std::collections::BTreeMap<String, String>,
) -> Result<rta::Rta, ControllerError> {
    let bad = |reason: String| ControllerError::Args {
        spec: spec.to_string(),
        reason: format!("{}: {reason}", path.display()),
    };
    let Some(recovery) = rta::recovery_of(metadata).map_err(bad)? else {
        return Ok(rta);
    };
    let c = build_checked(recovery, &|_, _| None, true).map_err(|e| {
        bad(format!(
            "metadata `{}` = `{recovery}`: {e}",
            rta::RECOVERY_KEY
        ))
    })?;
    Ok(rta.with_recovery(c, rta::recovery_limits_alpha(recovery)))
}

/// The training envelope of the policy file at `path`: the one it declares
/// (`observation_envelope`) or, for files without one, its normalisation mean ± 5σ.
///
/// # Errors
/// [`ControllerError::Args`] naming `spec` and the file.
pub fn policy_envelope(
    spec: &str,
    path: &std::path::Path,
) -> Result<rta::Envelope, ControllerError> {
    use rta::Envelope;
    let net = crate::format::onnx::read_onnx(path).map_err(|e| onnx_error(spec, e))?;
    let bad = |reason: String| ControllerError::Args {
        spec: spec.to_string(),
        reason: format!("{}: {reason}", path.display()),
    };
    let layout = crate::format::obs::ObsLayout::parse(&net.layout)
        .map_err(|_| bad(format!("observation layout `{}`", net.layout)))?;
    match Envelope::from_metadata(layout, &net.metadata).map_err(|e| bad(e.to_string()))? {
        Some(e) => Ok(e),
        // With history the envelope bounds the newest frame: the first `layout.len()` inputs.
        None => Envelope::from_normalisation(
            layout,
            &net.obs_mean[..layout.len().min(net.obs_mean.len())],
            &net.obs_var[..layout.len().min(net.obs_var.len())],
        )
        .map_err(|e| bad(e.to_string())),
    }
}

/// The policy file at `path` (its action bounds checked against `profile`, its observation
/// history's stride, if any, against the `control_period_s` it will be run at) under the run-time
/// assurance monitor with its training envelope, in `mode` (`Off`: the bare policy's commands,
/// bit for bit): what `onnx:PATH` builds, for callers that need the monitor's state (the daemon
/// says its hand-overs on STATUSTEXT).
///
/// # Errors
/// [`ControllerError::Args`] naming `onnx:PATH`.
pub fn monitored_policy(
    path: &std::path::Path,
    profile: &shearguard_core::sim::aircraft::ActuatorProfile,
    mode: rta::RtaMode,
    control_period_s: f64,
) -> Result<rta::Rta, ControllerError> {
    let spec = format!("onnx:{}", path.display());
    if mode == rta::RtaMode::Off {
        refuse_bare_rule_thrust(&format!("{BARE_ONNX}:{}", path.display()), path)?;
    }
    let p = onnx_policy::OnnxPolicy::load(path, None)
        .and_then(|p| p.check_profile(profile).map(|_| p))
        .and_then(|p| p.check_period(control_period_s).map(|_| p))
        .map_err(|e| onnx_error(&spec, e))?;
    let net = crate::format::onnx::read_onnx(path).map_err(|e| onnx_error(&spec, e))?;
    let rta = rta::Rta::new(Box::new(p), mode)
        .named(&spec)
        .with_envelope(policy_envelope(&spec, path)?)
        .with_thrust_rule_height(rta::thrust_rule_height_of(&net.metadata));
    with_declared_recovery(rta, &spec, path, &net.metadata)
}

/// A policy file that cannot be used as the controller `spec`.
fn onnx_error(spec: &str, e: crate::format::policy::PolicyError) -> ControllerError {
    ControllerError::Args {
        spec: spec.to_string(),
        reason: e.to_string(),
    }
}
