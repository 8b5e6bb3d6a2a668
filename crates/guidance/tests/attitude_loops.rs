//! The shared attitude loops (`shearguard_core::contract::loops`) flown through whole episodes:
//! they need `episode`, above `contract`, so they are this crate's integration tests.

use shearguard_core::contract::loops::*;
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::frames::wrap_pi;
use shearguard_core::scenario;
use shearguard_guidance::episode::{self, WarningMode};

struct Step {
    hold: PitchHold,
    target: f64,
    ctx: Option<EpisodeContext>,
}
impl Controller for Step {
    fn name(&self) -> String {
        "step".into()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.hold.reset();
        self.ctx = Some(ctx.clone());
    }
    fn command(&mut self, i: &ControlInput) -> shearguard_core::sim::actuators::Controls {
        let ctx = self.ctx.as_ref().unwrap();
        let g = LoopGains::default();
        let mut c = ctx.trim;
        if let Some(since) = i.warning_since_s {
            // The reference is ramped at 3°/s, as the escape controllers ramp theirs.
            let reference = ramp(
                ctx.trim_pitch_rad,
                self.target,
                3f64.to_radians(),
                i.obs.t_s - since,
            );
            c.elevator_rad = self.hold.elevator_rad(
                &g,
                &i.obs,
                reference,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            );
            c.aileron_rad = aileron_rad(
                &g,
                &i.obs,
                Some(ctx.initial_heading_rad),
                &ctx.profile.aileron,
            );
            c.rudder_rad = rudder_rad(&g, &i.obs, &ctx.profile.rudder);
        }
        c
    }
}

/// A 5° pitch-attitude change (reference ramped at 3°/s) in still air (6-DOF, paper
/// actuators): 90 % reached within 4 s, overshoot below 20 %, error below 0.5° from 10 s after
/// the step on; the elevator moves nose-up (negative) first.
#[test]
fn pitch_step_response_is_well_damped() {
    let mut sc = scenario::load("calm").unwrap();
    sc.encounter.warning_time_s = 5.0;
    let theta0 = sc.initial.trim.pitch_rad;
    let target = theta0 + 5f64.to_radians();
    let mut c = Step {
        hold: PitchHold::default(),
        target,
        ctx: None,
    };
    let ep = episode::fly(&sc, &mut c, WarningMode::Fixed, Some(0)).episode;
    let rows: Vec<_> = ep
        .rows
        .iter()
        .map(|r| r.snapshot)
        .filter(|s| s.t_s >= 5.0)
        .collect();
    let t90 = rows
        .iter()
        .find(|s| s.euler.pitch_rad >= theta0 + 0.9 * 5f64.to_radians())
        .map(|s| s.t_s - 5.0)
        .unwrap();
    assert!(t90 < 4.0, "90 % rise in {t90} s");
    let peak = rows
        .iter()
        .map(|s| s.euler.pitch_rad)
        .fold(f64::MIN, f64::max);
    assert!(
        peak - target < 0.2 * 5f64.to_radians(),
        "overshoot {} deg",
        (peak - target).to_degrees()
    );
    // Afterwards the attitude stays within 0.5° while the un-throttled phugoid trades speed
    // (the integral removes the trim offset slowly by design, to avoid wind-up overshoot).
    let worst = rows
        .iter()
        .filter(|s| s.t_s >= 15.0)
        .map(|s| (s.euler.pitch_rad - target).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.5f64.to_radians(),
        "attitude error up to {} deg",
        worst.to_degrees()
    );
    let first_move = rows
        .iter()
        .find(|s| {
            (s.actuators.elevator_rad - sc.initial.trim.elevator_rad).abs() > 0.5f64.to_radians()
        })
        .unwrap();
    assert!(
        first_move.actuators.elevator_rad < sc.initial.trim.elevator_rad,
        "a pull-up must be negative elevator"
    );
}

#[test]
fn ramp_and_wrap() {
    assert_eq!(ramp(0.0, 1.0, 0.5, 1.0), 0.5);
    assert_eq!(ramp(0.0, 1.0, 0.5, 3.0), 1.0);
    assert_eq!(ramp(1.0, 0.0, 0.5, 1.0), 0.5);
    assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-15);
}
