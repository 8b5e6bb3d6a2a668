//! The flight before the windshear warning, and the one place where it hands over to the escape.
//!
//! - [`ApproachMode`]: `trim-held` (the paper's idealisation: stick and throttle fixed at trim —
//!   the escape controller's own pre-warning commands, unchanged), `autopilot` (an AFDS
//!   glideslope/localizer coupled approach with autothrottle, [`autopilot`]) and `pilot` (the
//!   same task flown through the pilot model's delays and stick sampling); the fliers and the
//!   switch point live one layer up, in [`shearguard_guidance::episode::approach`].
//! - [`Runway`]: threshold, heading, ILS glideslope (3°, threshold crossing height 50 ft) and
//!   localizer geometry; deviations in angle and in dots.
//! - [`reference_speeds`]: V_SR from the aircraft file's stall model for the mass, V_ref = 1.23
//!   V_SR, V_app = V_ref + 5 kt (landing), V2 = 1.13 V_SR and the initial climb speed V2 + 10 kt
//!   (take-off).
//! - `episode::approach::Handover`: **the switch point**. Until the warning (fixed time or the detector) the
//!   approach mode flies; from the warning the escape controller does, for every controller
//!   alike. The campaign and the CLI ([`shearguard_learning::eval::episode::fly`]), the training environment
//!   ([`shearguard_learning::env`]), the vehicle endpoint (which flies the approach mode until the first
//!   command arrives) and the demo all go through it.
//!
//! Pure numeric core: no I/O, no tokio.

use crate::sim::aircraft::Aircraft;
use crate::units;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How the aircraft is flown before the warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ApproachMode {
    /// Stick and throttle at the trim commands (the paper's protocol; the default).
    #[default]
    TrimHeld,
    /// AFDS approach mode (glideslope + localizer) with the autothrottle holding V_app; on
    /// take-off, speed on pitch at V2 + 10 kt with take-off thrust and runway heading.
    Autopilot,
    /// The autopilot's task flown by the pilot model (perception delay, sampled stick).
    Pilot,
}

impl ApproachMode {
    /// The file spelling (`trim-held`, `autopilot`, `pilot`).
    pub fn as_str(self) -> &'static str {
        match self {
            ApproachMode::TrimHeld => "trim-held",
            ApproachMode::Autopilot => "autopilot",
            ApproachMode::Pilot => "pilot",
        }
    }
}

/// Flight phase of the encounter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Final approach to the runway (landing configuration).
    #[default]
    Approach,
    /// Initial climb after take-off (take-off configuration, gear up).
    Takeoff,
}

/// One glideslope dot, rad: full scale ±0.7° is two dots (docs/envelope.md#approach-before-the-warning).
pub const GLIDESLOPE_DOT_RAD: f64 = 0.35 * std::f64::consts::PI / 180.0;
/// One localizer dot, rad: full scale ±2.5° is two dots (a typical runway, docs/envelope.md#approach-before-the-warning).
pub const LOCALIZER_DOT_RAD: f64 = 1.25 * std::f64::consts::PI / 180.0;
/// Threshold crossing height of the ILS glidepath, m (50 ft).
pub const DEFAULT_TCH_M: f64 = 15.24;
/// Height over the departure end of the runway at the end of the take-off distance, m (35 ft,
/// the 14 CFR 25.113 screen height).
pub const TAKEOFF_SCREEN_HEIGHT_M: f64 = 10.668;

/// A runway with its ILS, NED about the scenario origin (the ground is at down = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Runway {
    /// Threshold (landing) or start of the take-off run (departure), north and east, m.
    pub threshold_ne_m: [f64; 2],
    /// Runway direction (landing or departure), rad true.
    pub heading_rad: f64,
    /// Glideslope angle, rad (positive).
    pub glideslope_rad: f64,
    /// Threshold crossing height of the glidepath, m.
    pub threshold_crossing_height_m: f64,
    /// Runway length, m (the localizer antenna sits at the far end).
    pub length_m: f64,
}

impl Runway {
    /// The unit vector along the runway (the landing or departure direction), NED.
    pub fn track(&self) -> Vector3<f64> {
        Vector3::new(self.heading_rad.cos(), self.heading_rad.sin(), 0.0)
    }

    fn right(&self) -> Vector3<f64> {
        Vector3::new(-self.heading_rad.sin(), self.heading_rad.cos(), 0.0)
    }

    /// Distance past the threshold along the runway direction, m (negative: short of it).
    pub fn along_m(&self, p: &Vector3<f64>) -> f64 {
        let d = p - Vector3::new(self.threshold_ne_m[0], self.threshold_ne_m[1], 0.0);
        d.dot(&self.track())
    }

    /// Distance right of the extended centreline, m.
    pub fn cross_m(&self, p: &Vector3<f64>) -> f64 {
        let d = p - Vector3::new(self.threshold_ne_m[0], self.threshold_ne_m[1], 0.0);
        d.dot(&self.right())
    }

    /// Along-track distance of the glidepath's ground point (GPIP) past the threshold, m.
    pub fn gpip_along_m(&self) -> f64 {
        self.threshold_crossing_height_m / self.glideslope_rad.tan()
    }

    /// Height of the glidepath at `along_m`, m.
    pub fn glidepath_height_m(&self, along_m: f64) -> f64 {
        (self.gpip_along_m() - along_m) * self.glideslope_rad.tan()
    }

    /// The along-track position where the glidepath is at `height_m`, m.
    pub fn along_at_glidepath_height_m(&self, height_m: f64) -> f64 {
        self.gpip_along_m() - height_m / self.glideslope_rad.tan()
    }

    /// A point on the extended centreline at `along_m`, NED, m (on the ground).
    pub fn point_ned_m(&self, along_m: f64) -> Vector3<f64> {
        Vector3::new(self.threshold_ne_m[0], self.threshold_ne_m[1], 0.0) + self.track() * along_m
    }

    /// Glideslope deviation, rad: the elevation angle seen from the GPIP minus the glideslope
    /// (positive above the path, as the needle's "fly down").
    pub fn glideslope_deviation_rad(&self, p: &Vector3<f64>) -> f64 {
        let d = self.gpip_along_m() - self.along_m(p);
        (-p.z).atan2(d) - self.glideslope_rad
    }

    /// Localizer deviation, rad, seen from the antenna at the far end (positive: right of the
    /// centreline).
    pub fn localizer_deviation_rad(&self, p: &Vector3<f64>) -> f64 {
        let d = self.length_m - self.along_m(p);
        self.cross_m(p).atan2(d)
    }
}

/// The reference speeds of a configuration for the aircraft's mass, EAS (≈ CAS at these
/// heights and speeds), m/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSpeeds {
    /// 1-g reference stall speed from the stall model: √(2 m g / (ρ0 S CLmax)).
    pub v_sr_mps: f64,
    /// Landing: V_ref = 1.23 V_SR (14 CFR 25.125(b)(2)(i)).
    pub v_ref_mps: f64,
    /// Landing: V_app = V_ref + 5 kt (still air, no wind additive).
    pub v_app_mps: f64,
    /// Take-off: V2 = 1.13 V_SR (the 14 CFR 25.107(b) minimum).
    pub v2_mps: f64,
    /// Take-off: the initial climb speed V2 + 10 kt.
    pub v_climb_mps: f64,
}

/// V_SR, V_ref, V_app, V2 and V2 + 10 kt for `ac` (its mass and current configuration's CLmax).
///
/// V_SR is the 1-g stall of the stall model with the tail's trim lift: `CLmax` of the wing plus
/// the elevator and stabiliser lift of a level trim just above the stall (10 % above the speed
/// `CLmax` alone gives; the tail's download raises the stall speed by about 0.5 %).
pub fn reference_speeds(ac: &Aircraft) -> ReferenceSpeeds {
    use crate::sim::trim::{self, TrimCondition, TrimUnknown};
    let rho0 = crate::sim::atmosphere::isa(0.0).density_kgpm3;
    let w = ac.mass_kg * units::G0_MPS2;
    let v_wing = (2.0 * w / (rho0 * ac.wing_area_m2 * ac.cl_max)).sqrt();
    let tail = trim::trim(
        ac,
        &TrimCondition {
            airspeed_mps: 1.1 * v_wing,
            flight_path_angle_rad: 0.0,
            height_m: 0.0,
            field_elevation_m: 0.0,
            stabilizer_units: ac.stabilizer.units,
            unknown: TrimUnknown::Elevator,
        },
    )
    .map_or(0.0, |t| {
        ac.aero.cl_elevator_per_rad * t.elevator_rad
            + ac.aero.cl_stabilizer_per_rad * ac.stabilizer_rad(t.stabilizer_units)
    });
    let cl_max = (ac.cl_max + tail).max(0.5 * ac.cl_max);
    let v_sr = (2.0 * w / (rho0 * ac.wing_area_m2 * cl_max)).sqrt();
    let v_ref = 1.23 * v_sr;
    let v2 = 1.13 * v_sr;
    ReferenceSpeeds {
        v_sr_mps: v_sr,
        v_ref_mps: v_ref,
        v_app_mps: v_ref + units::kt_to_mps(5.0),
        v2_mps: v2,
        v_climb_mps: v2 + units::kt_to_mps(10.0),
    }
}

/// The resolved approach (or departure) plan of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ApproachPlan {
    /// The mode flown before the warning.
    pub mode: ApproachMode,
    /// Approach or take-off.
    pub phase: Phase,
    /// The runway (stated by the scenario, or the default through the origin).
    pub runway: Runway,
    /// Speed the autothrottle (approach) or the pitch (take-off) holds, EAS, m/s.
    pub target_eas_mps: f64,
    /// The configuration's reference speeds.
    pub speeds: ReferenceSpeeds,
    /// The go-around: where the approach mode orders one, and where it levels off.
    pub go_around: GoAroundPlan,
    /// A heading-select turn the approach mode flies (`None`: none).
    #[serde(default)]
    pub turn: Option<TurnPlan>,
    /// A take-off from the runway (`initial.start = "runway"`); `None`: airborne.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub takeoff_run: Option<TakeoffRun>,
}

/// The default bank limit of a heading-select turn, rad (30°: the largest setting of the 737
/// AFDS's bank-angle selector, Boeing 737 FCOM, automatic flight: HDG SEL).
pub const DEFAULT_TURN_BANK_LIMIT_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// When a heading-select turn starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TurnStart {
    /// At this episode time, s.
    AtTime(f64),
    /// When the height above the runway first climbs through this, m (after having been
    /// below it: the take-off's or the go-around's climb).
    ClimbingThrough(f64),
}

/// A heading-select turn (docs/envelope.md#heading-select-turns): from its start the approach
/// mode's lateral mode becomes HDG SEL on `heading_rad`, within `bank_limit_rad`, and holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TurnPlan {
    /// The heading selected, rad (the runway heading plus the scenario's change, wrapped).
    pub heading_rad: f64,
    /// The heading change relative to the runway heading, rad (positive right): its sign is
    /// the direction of the turn.
    pub change_rad: f64,
    /// When the turn starts.
    pub start: TurnStart,
    /// The bank limit, rad.
    pub bank_limit_rad: f64,
}

/// A take-off from the runway: where the rolling start is, the speeds and the acceleration
/// height (docs/envelope.md#the-take-off-from-the-runway).
///
/// The speeds (EAS, m/s; ESTIMATES where marked):
/// - V_R = V2 − 6 kt (the 737-800's published take-off speeds at MTOW, flaps 5, put V_R about
///   6 kt below V2; an ESTIMATE for this model, whose V2 is 1.13 V_SR);
/// - the initial climb at V2 + 15 kt (Boeing 737 FCTM, take-off: the flight director's V2 + 15
///   to V2 + 25 kt with all engines);
/// - the flap manoeuvre speeds of the Boeing 737NG flap manoeuvre speed schedule (FCTM /
///   QRH: flaps 5 at V_REF40 + 30 kt, flaps 1 at V_REF40 + 50 kt, up at V_REF40 + 70 kt), with
///   the landing configuration's V_ref (flaps 30; this model has no flaps 40, whose V_ref is a
///   few knots lower: an ESTIMATE on the safe side). Each retraction is selected at or above
///   the manoeuvre speed of the flap in use (FCTM: "retract on schedule").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TakeoffRun {
    /// The rolling start's distance from the start of the runway, m.
    pub start_along_m: f64,
    /// The rolling start's airspeed, EAS, m/s.
    pub start_eas_mps: f64,
    /// Rotation speed V_R, EAS, m/s.
    pub v_r_mps: f64,
    /// The initial climb speed V2 + 15 kt, EAS, m/s.
    pub initial_climb_eas_mps: f64,
    /// The acceleration height above the runway, m.
    pub acceleration_height_m: f64,
    /// Manoeuvre speeds flaps 5, 1 and up, EAS, m/s.
    pub manoeuvre_speeds_mps: [f64; 3],
}

/// Default acceleration height above the runway, m (1,000 ft).
pub const DEFAULT_ACCELERATION_HEIGHT_M: f64 = 304.8;

impl TakeoffRun {
    /// The speeds for a take-off with the take-off configuration's `v2_mps` and the landing
    /// configuration's `v_ref_mps` (type docs).
    pub fn speeds(v2_mps: f64, v_ref_landing_mps: f64) -> (f64, f64, [f64; 3]) {
        let kt = units::kt_to_mps;
        (
            v2_mps - kt(6.0),
            v2_mps + kt(15.0),
            [
                v_ref_landing_mps + kt(30.0),
                v_ref_landing_mps + kt(50.0),
                v_ref_landing_mps + kt(70.0),
            ],
        )
    }
}

/// Default height the go-around climbs to and levels off at, m (1,500 ft above the runway).
pub const DEFAULT_GO_AROUND_ALTITUDE_M: f64 = 457.2;

/// The go-around of a plan (docs/envelope.md#the-go-around).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoAroundPlan {
    /// The approach mode orders a go-around when the height above the runway first falls to
    /// this, m (`None`: only after an escape).
    pub at_height_m: Option<f64>,
    /// The height above the runway the go-around climbs to and levels off at, m.
    pub altitude_m: f64,
}

impl Default for GoAroundPlan {
    fn default() -> Self {
        Self {
            at_height_m: None,
            altitude_m: DEFAULT_GO_AROUND_ALTITUDE_M,
        }
    }
}

/// The go-around's speeds for a landing-configuration V_ref, EAS, m/s: the command speed while
/// flaps 15 (V_ref + 15 kt, between the flaps-15 manoeuvre speed V_ref + 20 kt and the V_ref + 5
/// kt of the approach), the speed at which flaps 5 are selected (V_ref + 20 kt) and the flaps-5
/// manoeuvre speed flown after the retraction (V_ref + 30 kt): the 737's flap manoeuvre-speed
/// schedule (Boeing 737 FCTM, go-around and missed approach; flap extension and retraction).
pub fn go_around_speeds_mps(v_ref_mps: f64) -> [f64; 3] {
    [
        v_ref_mps + units::kt_to_mps(15.0),
        v_ref_mps + units::kt_to_mps(20.0),
        v_ref_mps + units::kt_to_mps(30.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rwy() -> Runway {
        Runway {
            threshold_ne_m: [0.0, 0.0],
            heading_rad: 0.0,
            glideslope_rad: 3f64.to_radians(),
            threshold_crossing_height_m: DEFAULT_TCH_M,
            length_m: 3000.0,
        }
    }

    #[test]
    fn glidepath_crosses_the_threshold_at_50_ft() {
        let r = rwy();
        assert!((r.glidepath_height_m(0.0) - 15.24).abs() < 1e-9);
        // 3° over 1 km: 52.4 m.
        let dh = r.glidepath_height_m(-1000.0) - r.glidepath_height_m(0.0);
        assert!((dh - 1000.0 * 3f64.to_radians().tan()).abs() < 1e-9);
        let a = r.along_at_glidepath_height_m(300.0);
        assert!((r.glidepath_height_m(a) - 300.0).abs() < 1e-9);
        // On the path: zero deviation; 1 dot above at the angle 3.35°.
        let p = Vector3::new(a, 0.0, -300.0);
        assert!(r.glideslope_deviation_rad(&p).abs() < 1e-12);
        let d = r.gpip_along_m() - a;
        let h1 = d * (3.35f64.to_radians()).tan();
        let p1 = Vector3::new(a, 0.0, -h1);
        assert!((r.glideslope_deviation_rad(&p1) / GLIDESLOPE_DOT_RAD - 1.0).abs() < 1e-9);
        // Right of the centreline is a positive localizer deviation.
        let p2 = Vector3::new(a, 50.0, -300.0);
        assert!(r.localizer_deviation_rad(&p2) > 0.0);
    }

    #[test]
    fn reference_speeds_follow_the_published_vref30() {
        // docs/aircraft.md#reference-speeds / §10 fact 8: Vref30 = 1.23 VSR0 = 147 ± 4 kt at 64 t; V/VSR = 1.19 at
        // 75 m/s TAS / 500 m.
        let ac = Aircraft::b737_800("paper").unwrap();
        let s = reference_speeds(&ac);
        let vref_kt = units::mps_to_kt(s.v_ref_mps);
        assert!((vref_kt - 147.0).abs() < 4.0, "Vref {vref_kt} kt");
        assert!((s.v_app_mps - s.v_ref_mps - units::kt_to_mps(5.0)).abs() < 1e-12);
        let ac60 = ac.clone().with_mass(60_000.0);
        let s60 = reference_speeds(&ac60);
        // Scales with √m; the [S3] table gives 142 kt at 60 t.
        assert!((units::mps_to_kt(s60.v_ref_mps) - 142.0).abs() < 4.0);
        assert!((s60.v_ref_mps / s.v_ref_mps - (60.0f64 / 64.0).sqrt()).abs() < 1e-12);
    }
}
