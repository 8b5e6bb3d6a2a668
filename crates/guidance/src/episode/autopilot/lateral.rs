//! The autopilot's lateral modes (docs/envelope.md#approach-before-the-warning): the
//! localizer (LOC) on the approach, the runway heading on the take-off and the go-around, and
//! heading select (HDG SEL) for a scenario's turn; and what a turn asks of the pitch axis.
//!
//! # Localizer: a ground-track law, gain-scheduled with height
//! A beam coupler flies the aircraft's *ground track* onto the centreline (Blakelock, *Automatic
//! Control of Aircraft and Missiles*, 2nd ed., Wiley 1991: the lateral beam-guidance coupler;
//! the Boeing 737 FCOM, automatic flight, LOC: the AFDS captures and tracks the localizer,
//! correcting for the drift). With the cross-track distance `y` (right positive, the localizer
//! deviation), its rate `ẏ = V_g sin(χ − ψ_rwy)` from the ground velocity (IRS/GPS, what the
//! aircraft measures: no wind truth), the track command is
//! `χ_c = ψ_rwy − atan((y + T ẏ) / D) − i` (|χ_c − ψ_rwy| ≤ 30°) and the heading flown is
//! `ψ_c = χ_c + (ψ − χ)`: the command plus the measured drift angle, so a steady crosswind
//! leaves no standing offset. The bank command is `φ_c = K_ψ (ψ_c − ψ) = K_ψ (χ_c − χ)`
//! (|φ_c| ≤ 15°, the AFDS's approach bank limit).
//!
//! The loop, with `χ̇ = g φ / V_g` and `ẏ ≈ V_g (χ − ψ_rwy)`, is
//! `ÿ + g K_ψ (T/D + 1/V_g) ẏ + (g K_ψ / D) y = 0`: `ω_n = √(g K_ψ / D)` and the lead `T`
//! follows from the damping `ζ = 0.7`: `T = D (2ζ ω_n / (g K_ψ) − 1/V_g)` (≥ 0). The distance
//! scale `D` tightens as the aircraft nears the runway, as the beam's angular sensitivity grows
//! (its deviation is an angle from the far-end antenna): 1,000 m above 500 ft, 250 m below
//! 100 ft, linear in height between. At 70 m/s that is `ω_n` 0.10 → 0.20 rad/s (`T` 1.6 →
//! 3.5 s), still a fifth of the 1 rad/s roll loop. A small integral
//! `i̇ = y / (D T_i)`, `T_i = 40 s` (a zero at 0.025 rad/s, well below `ω_n`), integrating only
//! within 60 m of the centreline and bounded to ±3° of track, takes out what is left (a
//! sideslip bias, a slowly turning wind).
//!
//! # Heading select
//! `φ_c = K_sel (ψ_sel − ψ)` with `K_sel = ω_ψ V / g` (a heading loop of
//! [`HEADING_SELECT_RADPS`], a third of the roll loop's bandwidth, since `ψ̇ = g φ / V`), within
//! the scenario's bank limit (default 30°, the largest setting of
//! the 737's bank-angle selector; Boeing 737 FCOM, automatic flight: HDG SEL), turning the way of
//! the heading change's sign, then holding the heading. In every mode the bank command moves at
//! most [`ROLL_RATE_RADPS`] (an AFDS rolls into a turn at a few degrees per second).
//!
//! # The pitch axis in a bank
//! A level turn needs the load factor `n = 1/cos φ`: the pitch command gets the feed-forward
//! `Δθ = (n − 1) W / (q̄ S CLα)` (the angle of attack for the extra lift; what a pilot's
//! back-pressure does), and the pitch damper and the yaw damper act on the body rates less the
//! steady turn's `q = ψ̇ sin φ cos θ`, `r = ψ̇ cos φ cos θ` with `ψ̇ = g tan φ / V` (the washout
//! of a transport yaw damper, Blakelock 1991: without it the dampers oppose the turn).

use super::Autopilot;
use serde::Serialize;
use shearguard_core::approach::{Phase, TurnPlan, TurnStart};
use shearguard_core::contract::Observation;
use shearguard_core::contract::loops;
use shearguard_core::frames::wrap_pi;
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::units::G0_MPS2;

/// The localizer's distance scale far from the runway, m.
pub const LOC_DISTANCE_FAR_M: f64 = 1000.0;
/// The localizer's distance scale close to the runway, m.
pub const LOC_DISTANCE_NEAR_M: f64 = 250.0;
/// The height above which the far scale holds, m (500 ft).
pub const LOC_TIGHTEN_ABOVE_M: f64 = 152.4;
/// The height below which the near scale holds, m (100 ft).
pub const LOC_TIGHT_BELOW_M: f64 = 30.48;
/// The damping ratio the localizer's lead is chosen for.
pub const LOC_DAMPING: f64 = 0.7;
/// The integral's time constant, s.
pub const LOC_INTEGRAL_TIME_S: f64 = 40.0;
/// The integral's bound, rad of track (3°).
pub const LOC_INTEGRAL_LIMIT_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// The integral integrates only within this distance of the centreline, m.
pub const LOC_INTEGRAL_WITHIN_M: f64 = 60.0;
/// Bank-command rate limit, rad/s (5°/s; an ESTIMATE of an AFDS roll-in rate).
pub const ROLL_RATE_RADPS: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Heading select's heading-loop bandwidth, rad/s (a third of the 1 rad/s roll loop).
pub const HEADING_SELECT_RADPS: f64 = 0.3;
/// The pitch feed-forward's bank limit, rad (the load factor is taken at most at 45°).
const FEED_FORWARD_MAX_BANK_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// The lateral mode in command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LateralMode {
    /// LOC: the centreline's ground track (approach).
    Localizer,
    /// The runway heading, wings level (take-off, go-around).
    RunwayHeading,
    /// HDG SEL: the scenario's turn to a heading.
    HeadingSelect,
}

/// The localizer's distance scale `D` at the height `h_m` above the runway, m (module docs).
pub fn localizer_distance_m(h_m: f64) -> f64 {
    let u = ((h_m - LOC_TIGHT_BELOW_M) / (LOC_TIGHTEN_ABOVE_M - LOC_TIGHT_BELOW_M)).clamp(0.0, 1.0);
    LOC_DISTANCE_NEAR_M + u * (LOC_DISTANCE_FAR_M - LOC_DISTANCE_NEAR_M)
}

/// The localizer's lead `T` for the distance scale `d_m`, the heading gain `k_heading` (rad of
/// bank per rad) and the ground speed `vg_mps`, s (module docs: damping [`LOC_DAMPING`]).
pub fn localizer_lead_s(d_m: f64, k_heading: f64, vg_mps: f64) -> f64 {
    let gk = G0_MPS2 * k_heading.max(1e-6);
    let wn = (gk / d_m).sqrt();
    (d_m * (2.0 * LOC_DAMPING * wn / gk - 1.0 / vg_mps.max(1.0))).max(0.0)
}

/// The lateral modes' state.
#[derive(Debug, Clone, PartialEq)]
pub struct Lateral {
    turn: Option<TurnPlan>,
    turn_since_s: Option<f64>,
    below_turn_height: bool,
    integral_rad: f64,
    bank_cmd_rad: f64,
    last_t_s: Option<f64>,
    weight_n: f64,
    lift_slope_area_m2: f64,
}

impl Lateral {
    /// The lateral modes of `scenario` (its turn, its aircraft's weight and lift slope).
    pub fn new(scenario: &Scenario) -> Self {
        let ac = &scenario.aircraft;
        Self {
            turn: scenario.approach.turn,
            turn_since_s: None,
            below_turn_height: false,
            integral_rad: 0.0,
            bank_cmd_rad: 0.0,
            last_t_s: None,
            weight_n: ac.mass_kg * G0_MPS2,
            lift_slope_area_m2: ac.wing_area_m2 * ac.aero.cl_alpha_per_rad,
        }
    }

    /// When the turn started, s (`None`: not yet, or no turn).
    pub fn turn_since_s(&self) -> Option<f64> {
        self.turn_since_s
    }

    /// The bank command now, rad.
    pub fn bank_command_rad(&self) -> f64 {
        self.bank_cmd_rad
    }

    /// The pitch feed-forward of a banked turn at `s`, rad (module docs).
    pub fn turn_pitch_rad(&self, s: &Snapshot) -> f64 {
        let phi = s.euler.roll_rad.abs().min(FEED_FORWARD_MAX_BANK_RAD);
        let lift_per_rad = s.qbar_pa.max(100.0) * self.lift_slope_area_m2;
        (1.0 / phi.cos() - 1.0) * self.weight_n / lift_per_rad
    }
}

/// The steady turn's body pitch and yaw rates at the attitude of `obs`, rad/s (module docs).
fn steady_turn_rates_radps(obs: &Observation) -> (f64, f64) {
    let phi = obs.roll_rad.clamp(-1.2, 1.2);
    let psi_dot = G0_MPS2 * phi.tan() / obs.airspeed_mps.max(30.0);
    let c = obs.pitch_rad.cos();
    (psi_dot * phi.sin() * c, psi_dot * phi.cos() * c)
}

impl Autopilot {
    /// The lateral mode in command at `s` (starting the scenario's turn when it is due).
    pub fn lateral_mode(&mut self, s: &Snapshot) -> LateralMode {
        let lat = &mut self.lateral;
        if let Some(turn) = lat.turn
            && lat.turn_since_s.is_none()
        {
            let due = match turn.start {
                TurnStart::AtTime(t) => s.t_s >= t,
                TurnStart::ClimbingThrough(h) => {
                    lat.below_turn_height |= s.height_m < h;
                    lat.below_turn_height && s.height_m >= h
                }
            };
            if due {
                lat.turn_since_s = Some(s.t_s);
            }
        }
        if lat.turn_since_s.is_some() {
            LateralMode::HeadingSelect
        } else if self.go_around.is_none() && self.plan.phase == Phase::Approach {
            LateralMode::Localizer
        } else {
            LateralMode::RunwayHeading
        }
    }

    /// The bank command of the lateral mode in command, rad, before the roll-rate limit.
    fn bank_target_rad(&mut self, s: &Snapshot, obs: &Observation, dt: f64) -> f64 {
        let k = self.loops.heading_p;
        let rwy = self.plan.runway;
        match self.lateral_mode(s) {
            LateralMode::Localizer => {
                let y = rwy.cross_m(&s.position_ned_m);
                let (vn, ve) = (s.velocity_ned_mps.x, s.velocity_ned_mps.y);
                let vg = vn.hypot(ve).max(1.0);
                let track = ve.atan2(vn);
                let y_rate = vg * (track - rwy.heading_rad).sin();
                let d = localizer_distance_m(s.height_m);
                let lead = localizer_lead_s(d, k, vg);
                let lat = &mut self.lateral;
                if y.abs() <= LOC_INTEGRAL_WITHIN_M {
                    lat.integral_rad = (lat.integral_rad + y / (d * LOC_INTEGRAL_TIME_S) * dt)
                        .clamp(-LOC_INTEGRAL_LIMIT_RAD, LOC_INTEGRAL_LIMIT_RAD);
                }
                let max = self.gains.max_intercept_rad;
                let intercept =
                    (((y + lead * y_rate) / d).atan() + lat.integral_rad).clamp(-max, max);
                let track_cmd = rwy.heading_rad - intercept;
                // The heading flown: the track command plus the measured drift angle (ψ − χ).
                let heading_cmd = track_cmd + wrap_pi(obs.yaw_rad - track);
                (k * wrap_pi(heading_cmd - obs.yaw_rad))
                    .clamp(-self.gains.max_bank_rad, self.gains.max_bank_rad)
            }
            LateralMode::RunwayHeading => (k * wrap_pi(rwy.heading_rad - obs.yaw_rad))
                .clamp(-self.gains.max_bank_rad, self.gains.max_bank_rad),
            LateralMode::HeadingSelect => {
                let Some(turn) = self.lateral.turn else {
                    return 0.0;
                };
                let mut err = wrap_pi(turn.heading_rad - obs.yaw_rad);
                // Near 180° to go the shorter way is ambiguous: turn the way ordered.
                if err.abs() > 3.0 && err.signum() != turn.change_rad.signum() {
                    err = -err.signum() * (2.0 * std::f64::consts::PI - err.abs());
                }
                // The heading loop at HEADING_SELECT_RADPS: ψ̇ = g φ / V, so K = ω V / g.
                let k_sel = HEADING_SELECT_RADPS * obs.airspeed_mps.max(30.0) / G0_MPS2;
                (k_sel * err).clamp(-turn.bank_limit_rad, turn.bank_limit_rad)
            }
        }
    }

    /// The lever as set and the surfaces that fly the pitch command (plus a turn's
    /// feed-forward) and the lateral mode's bank (shared by the approach modes and the
    /// go-around).
    pub(super) fn surfaces(&mut self, s: &Snapshot, obs: &Observation) -> Controls {
        let dt = self.lateral.last_t_s.map_or(0.0, |t| (s.t_s - t).max(0.0));
        self.lateral.last_t_s = Some(s.t_s);
        let target = self.bank_target_rad(s, obs, dt);
        self.lateral.bank_cmd_rad =
            loops::ramp(self.lateral.bank_cmd_rad, target, ROLL_RATE_RADPS, dt);
        // The dampers act on the rates less the steady turn's (their washout).
        let (q_turn, r_turn) = steady_turn_rates_radps(obs);
        let mut damped = *obs;
        damped.rates_body_radps[1] -= q_turn;
        damped.rates_body_radps[2] -= r_turn;
        let pitch_ref = self.pitch_cmd_rad + self.lateral.turn_pitch_rad(s);
        let p = &self.profile;
        Controls {
            throttle: self.lever,
            elevator_rad: self.hold.elevator_rad(
                &self.loops,
                &damped,
                pitch_ref,
                self.trim.elevator_rad,
                &p.elevator,
            ),
            aileron_rad: loops::aileron_for_bank_rad(
                &self.loops,
                obs,
                self.lateral.bank_cmd_rad,
                &p.aileron,
            ),
            rudder_rad: loops::rudder_rad(&self.loops, &damped, &p.rudder),
        }
    }
}
