//! WGS84 Earth model (docs/design.md §3): radii, normal gravity, Earth and transport rates in ENU.

use nalgebra::Vector3;

/// WGS84 semi-major axis, m.
pub const A: f64 = 6_378_137.0;
/// WGS84 first eccentricity squared.
pub const E2: f64 = 0.006_694_379_990_14;
/// Earth rotation rate, rad/s.
pub const OMEGA_E: f64 = 7.292_115e-5;
/// Standard gravity g₀ (CGPM 1901; ISO 80000-3), m/s² per g: the unit of every `_g`
/// and `_mg` field, never the local gravity of a navigation equation.
pub const G0: f64 = 9.80665;

// Normal gravity coefficients (docs/design.md §3).
const G_A1: f64 = 9.780_326_771_4;
const G_A2: f64 = 0.005_279_041_4;
const G_A3: f64 = 0.000_023_271_8;
const G_A4: f64 = -3.087_691_089e-6;
const G_A5: f64 = 4.397_731e-9;
const G_A6: f64 = 7.21e-13;

/// Earth model switches; a scenario may turn Earth rotation off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Earth {
    /// Whether the Earth rotates (ω_ie ≠ 0).
    pub rotation: bool,
}

impl Default for Earth {
    fn default() -> Self {
        Earth { rotation: true }
    }
}

impl Earth {
    /// Meridian and prime-vertical radii (R_M, R_N) at latitude `lat`, m.
    pub fn radii(&self, lat: f64) -> (f64, f64) {
        let s = lat.sin();
        self.radii_sin2(s * s)
    }

    /// Radii (R_M, R_N) from sin²φ, so a caller that already has sin φ saves a sine.
    #[inline]
    pub fn radii_sin2(&self, s2: f64) -> (f64, f64) {
        let d = 1.0 - E2 * s2;
        let sd = d.sqrt();
        let rn = A / sd;
        let rm = A * (1.0 - E2) / (d * sd);
        (rm, rn)
    }

    /// Normal gravity magnitude at latitude `lat` and height `h`, m/s².
    pub fn gravity(&self, lat: f64, h: f64) -> f64 {
        let s = lat.sin();
        self.gravity_sin2(s * s, h)
    }

    /// Normal gravity from sin²φ and height `h`, m/s² (docs/design.md §3 series).
    #[inline]
    pub fn gravity_sin2(&self, s2: f64, h: f64) -> f64 {
        G_A1 * (1.0 + G_A2 * s2 + G_A3 * s2 * s2) + (G_A4 + G_A5 * s2) * h + G_A6 * h * h
    }

    /// Earth rate in the local-level (ENU) frame, rad/s.
    pub fn omega_ie(&self, lat: f64) -> Vector3<f64> {
        if self.rotation {
            Vector3::new(0.0, OMEGA_E * lat.cos(), OMEGA_E * lat.sin())
        } else {
            Vector3::zeros()
        }
    }

    /// Transport rate ω_el in ENU for velocity `v` = [v_E, v_N, v_U], rad/s.
    pub fn omega_el(&self, lat: f64, h: f64, v: &Vector3<f64>) -> Vector3<f64> {
        let (rm, rn) = self.radii(lat);
        Vector3::new(-v.y / (rm + h), v.x / (rn + h), v.x * lat.tan() / (rn + h))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_matches_wgs84_at_equator_and_pole() {
        let e = Earth::default();
        assert!((e.gravity(0.0, 0.0) - 9.780_326_771_4).abs() < 1e-12);
        // Somigliana value at the pole is 9.832 184 9378 m/s²; the series is accurate to ~1e-6.
        assert!((e.gravity(std::f64::consts::FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 2e-6);
    }

    #[test]
    fn radii_at_equator() {
        let (rm, rn) = Earth::default().radii(0.0);
        assert!((rn - A).abs() < 1e-9);
        assert!((rm - A * (1.0 - E2)).abs() < 1e-9);
    }
}
