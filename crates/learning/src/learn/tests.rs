//! Tests across the learning modules: what `export` makes of what `ppo` trained (here, above
//! both, so that neither module's tests import the other).

use super::ppo::tests::tiny;
use super::ppo::{Algorithm, CriticInput, Trainer};
use crate::env::{self, EnvConfig};

/// The exported network's action equals the agent's mean action mapped to the limits.
fn assert_export_is_the_mean_action(t: &Trainer, sc: &shearguard_core::scenario::Scenario) {
    let (lo, hi) = shearguard_guidance::format::obs::action_bounds(&sc.aircraft.profile);
    let net = super::export::policy_net(
        &t.learner.agent,
        t.learner.cfg.env.layout,
        t.learner.cfg.env.history,
        lo,
        hi,
        Default::default(),
    );
    let mut e = env::Env::new(sc, EnvConfig::default()).unwrap();
    let o = e.reset(77).unwrap();
    let want =
        shearguard_guidance::format::obs::to_physical(&t.learner.agent.mean_action(&o), &lo, &hi);
    let got = net.forward(&o);
    for i in 0..4 {
        assert!((want[i] - got[i]).abs() < 1e-5, "{want:?} vs {got:?}");
    }
}

#[test]
fn the_exported_policy_is_the_mean_action_for_both_critics() {
    let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
    let mut t = Trainer::new(&sc, tiny(Algorithm::MrPpo)).unwrap();
    while !t.finished() {
        t.iterate();
    }
    assert_export_is_the_mean_action(&t, &sc);
    // The asymmetric critic sees the true state; the policy file stays observation-only.
    let mut cfg = tiny(Algorithm::ArPpo);
    cfg.ppo.critic = CriticInput::Privileged;
    let mut a = Trainer::new(&sc, cfg).unwrap();
    for _ in 0..3 {
        a.iterate();
    }
    assert_export_is_the_mean_action(&a, &sc);
}

/// The exported metadata says who commands thrust in the warning, from the training
/// environment: `rule` when the thrust rule overrode the throttle output in training, `policy`
/// when the network's throttle output was flown.
#[test]
fn the_exported_metadata_names_the_thrust_authority() {
    use shearguard_guidance::control::rta::{ThrustAuthority, thrust_authority_of};
    let mut cfg = tiny(Algorithm::ArPpo);
    for (rule, want) in [
        (true, ThrustAuthority::Rule),
        (false, ThrustAuthority::Policy),
    ] {
        cfg.env.thrust_rule = rule;
        let m = super::export::metadata(&cfg, "paper-nominal", &[]);
        assert_eq!(
            thrust_authority_of(&m),
            Ok(Some(want)),
            "thrust rule {rule}"
        );
    }
    // The operational environment flies the rule; the paper's does not.
    cfg.env = EnvConfig::operational(cfg.env.layout);
    let m = super::export::metadata(&cfg, "ops-train", &[]);
    assert_eq!(m["thrust_authority"], "rule");
}
