//! International Standard Atmosphere (ISO 2533 / ICAO Doc 7488), troposphere (below 11 km).

/// Sea-level standard temperature, K.
pub const T0_K: f64 = 288.15;
/// Sea-level standard pressure, Pa.
pub const P0_PA: f64 = 101_325.0;
/// Sea-level standard density, kg/m³.
pub const RHO0_KGPM3: f64 = 1.225;
/// Tropospheric lapse rate, K/m.
pub const LAPSE_KPM: f64 = 0.0065;
/// Specific gas constant of dry air, J/(kg K).
pub const R_AIR_JPKGK: f64 = 287.052_87;
/// Ratio of specific heats of air.
pub const GAMMA_AIR: f64 = 1.4;
/// Standard gravity, m/s².
pub const G0_MPS2: f64 = crate::units::G0_MPS2;

/// The atmosphere at one altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atmosphere {
    /// Static temperature, K.
    pub temperature_k: f64,
    /// Static pressure, Pa.
    pub pressure_pa: f64,
    /// Density, kg/m³.
    pub density_kgpm3: f64,
    /// Speed of sound, m/s.
    pub speed_of_sound_mps: f64,
    /// ln(ρ/ρ0), kept so thrust lapse σ^k costs one exp.
    pub ln_sigma: f64,
}

impl Atmosphere {
    /// Density ratio σ = ρ/ρ0.
    #[inline]
    pub fn sigma(&self) -> f64 {
        self.density_kgpm3 / RHO0_KGPM3
    }
}

/// ISA at a geopotential altitude above mean sea level, m (clamped to the troposphere,
/// −500 m … 11 km; the 0.04 m geometric/geopotential difference at 500 m is neglected).
#[inline]
pub fn isa(altitude_msl_m: f64) -> Atmosphere {
    let h = altitude_msl_m.clamp(-500.0, 11_000.0);
    let temperature_k = T0_K - LAPSE_KPM * h;
    let exponent = G0_MPS2 / (LAPSE_KPM * R_AIR_JPKGK);
    // p/p0 = θ^n and ρ/ρ0 = θ^(n−1) with θ = T/T0: one logarithm, two exponentials.
    let ln_theta = (temperature_k / T0_K).ln();
    let pressure_pa = P0_PA * (exponent * ln_theta).exp();
    let ln_sigma = (exponent - 1.0) * ln_theta + (P0_PA / (R_AIR_JPKGK * T0_K) / RHO0_KGPM3).ln();
    let density_kgpm3 = pressure_pa / (R_AIR_JPKGK * temperature_k);
    let speed_of_sound_mps = (GAMMA_AIR * R_AIR_JPKGK * temperature_k).sqrt();
    Atmosphere {
        temperature_k,
        pressure_pa,
        density_kgpm3,
        speed_of_sound_mps,
        ln_sigma,
    }
}

/// Equivalent airspeed from true airspeed, m/s.
#[inline]
pub fn eas_from_tas_mps(tas_mps: f64, atmosphere: &Atmosphere) -> f64 {
    tas_mps * atmosphere.sigma().sqrt()
}

/// Calibrated airspeed from true airspeed (subsonic, compressible), m/s.
pub fn cas_from_tas_mps(tas_mps: f64, atmosphere: &Atmosphere) -> f64 {
    let g = GAMMA_AIR;
    let mach = tas_mps / atmosphere.speed_of_sound_mps;
    let qc =
        atmosphere.pressure_pa * ((1.0 + 0.5 * (g - 1.0) * mach * mach).powf(g / (g - 1.0)) - 1.0);
    let a0 = (g * R_AIR_JPKGK * T0_K).sqrt();
    a0 * ((2.0 / (g - 1.0)) * ((qc / P0_PA + 1.0).powf((g - 1.0) / g) - 1.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::mps_to_kt;

    /// docs/aircraft.md#checks-against-published-facts fact 1.
    #[test]
    fn isa_at_500_m_matches_published_values() {
        let a = isa(500.0);
        assert!(
            (a.density_kgpm3 - 1.1673).abs() < 0.0005,
            "rho = {}",
            a.density_kgpm3
        );
        assert!((a.speed_of_sound_mps - 338.4).abs() < 0.1);
        assert!((75.0 / a.speed_of_sound_mps - 0.2216).abs() < 0.0005);
        assert!((eas_from_tas_mps(75.0, &a) - 73.21).abs() < 0.02);
        let cas_kt = mps_to_kt(cas_from_tas_mps(75.0, &a));
        assert!((cas_kt - 142.35).abs() < 0.3, "CAS = {cas_kt} kt");
    }

    #[test]
    fn sea_level_is_standard() {
        let a = isa(0.0);
        assert!((a.density_kgpm3 - RHO0_KGPM3).abs() < 1e-4);
        assert!((a.speed_of_sound_mps - 340.294).abs() < 0.01);
        // Tabulated ISA at 1000 m: 0.90748 relative density... rho = 1.11164 kg/m3, T = 281.65 K.
        let a = isa(1000.0);
        assert!((a.density_kgpm3 - 1.11164).abs() < 2e-4);
        assert!((a.ln_sigma.exp() - a.sigma()).abs() < 1e-12);
        assert!((a.temperature_k - 281.65).abs() < 1e-9);
    }
}
