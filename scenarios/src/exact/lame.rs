//! Lamé's thick-walled cylinder under internal gauge pressure, plane strain, small strain
//! (the exact solution of the paper's validation problem; validation.md §1.3).
//!
//! A cylinder r_i ≤ r ≤ r_o, gauge pressure P on the bore, 0 outside. With
//! A = P r_i²/(r_o² − r_i²):
//!
//! * σ_r(r) = A(1 − r_o²/r²), σ_θ(r) = A(1 + r_o²/r²), so σ_r + σ_θ = 2A everywhere;
//! * σ_z = ν(σ_r + σ_θ) = 2νA (plane strain, ε_z = 0);
//! * mean stress −p = (σ_r + σ_θ + σ_z)/3, p = −2(1 + ν)A/3 (tensile for P > 0);
//! * radial displacement u(r) = ((1 + ν)/E)[(1 − 2ν)A r + A r_o²/r].

/// The cylinder, its material and its load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LameCylinder {
    /// Bore radius r_i (m).
    pub inner_radius: f64,
    /// Outer radius r_o (m).
    pub outer_radius: f64,
    /// Gauge pressure on the bore P (Pa).
    pub pressure: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
}

impl LameCylinder {
    /// A = P r_i²/(r_o² − r_i²) (Pa).
    pub fn a(&self) -> f64 {
        let (ri2, ro2) = (self.inner_radius.powi(2), self.outer_radius.powi(2));
        self.pressure * ri2 / (ro2 - ri2)
    }

    /// Radial stress σ_r(r) (Pa, tension positive).
    pub fn sigma_r(&self, r: f64) -> f64 {
        self.a() * (1.0 - (self.outer_radius / r).powi(2))
    }

    /// Hoop stress σ_θ(r) (Pa).
    pub fn sigma_theta(&self, r: f64) -> f64 {
        self.a() * (1.0 + (self.outer_radius / r).powi(2))
    }

    /// Axial stress σ_z = 2νA (Pa).
    pub fn sigma_z(&self) -> f64 {
        2.0 * self.poisson_ratio * self.a()
    }

    /// Pressure (negative mean stress) p = −2(1 + ν)A/3 (Pa).
    pub fn mean_pressure(&self) -> f64 {
        -2.0 * (1.0 + self.poisson_ratio) * self.a() / 3.0
    }

    /// Radial displacement u(r) (m).
    pub fn radial_displacement(&self, r: f64) -> f64 {
        let (e, nu, a) = (self.youngs_modulus, self.poisson_ratio, self.a());
        (1.0 + nu) / e * ((1.0 - 2.0 * nu) * a * r + a * self.outer_radius.powi(2) / r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's steel cylinder: K = 117 GPa, G = 43.8 GPa, 19.4 MPa.
    fn steel() -> LameCylinder {
        let (k, g) = (117e9, 43.8e9);
        LameCylinder {
            inner_radius: 0.5,
            outer_radius: 1.0,
            pressure: 19.4e6,
            youngs_modulus: 9.0 * k * g / (3.0 * k + g),
            poisson_ratio: (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
        }
    }

    #[test]
    fn stresses_satisfy_radial_equilibrium_and_the_boundary_loads() {
        let c = steel();
        // dσ_r/dr + (σ_r − σ_θ)/r = 0, by central differences.
        for k in 0..=20 {
            let r = 0.51 + 0.0048 * k as f64;
            let h = 1e-5;
            let dsr = (c.sigma_r(r + h) - c.sigma_r(r - h)) / (2.0 * h);
            let residual = dsr + (c.sigma_r(r) - c.sigma_theta(r)) / r;
            assert!(
                residual.abs() < 1e-6 * c.pressure,
                "r = {r}: residual {residual} Pa/m"
            );
        }
        assert!((c.sigma_r(0.5) + c.pressure).abs() < 1e-9 * c.pressure);
        assert!(c.sigma_r(1.0).abs() < 1e-9 * c.pressure);
    }

    #[test]
    fn displacement_is_compatible_with_the_stresses() {
        // Plane-strain Hooke's law: ε_θ = u/r and ε_r = du/dr must equal
        // ((1+ν)/E)[(1−ν)σ_θ − νσ_r] and ((1+ν)/E)[(1−ν)σ_r − νσ_θ].
        let c = steel();
        let (e, nu) = (c.youngs_modulus, c.poisson_ratio);
        for r in [0.5, 0.6, 0.75, 0.9, 1.0] {
            let h = 1e-5;
            let eps_r = (c.radial_displacement(r + h) - c.radial_displacement(r - h)) / (2.0 * h);
            let eps_t = c.radial_displacement(r) / r;
            let (sr, st) = (c.sigma_r(r), c.sigma_theta(r));
            let hooke_r = (1.0 + nu) / e * ((1.0 - nu) * sr - nu * st);
            let hooke_t = (1.0 + nu) / e * ((1.0 - nu) * st - nu * sr);
            assert!((eps_r - hooke_r).abs() < 1e-9 * hooke_t.abs(), "r = {r}");
            assert!((eps_t - hooke_t).abs() < 1e-12 * hooke_t.abs(), "r = {r}");
        }
        // The published numbers of validation.md §1.3.
        assert!((c.a() - 6.467e6).abs() < 1e3);
        assert!((c.radial_displacement(0.5) - 1.60e-4).abs() < 0.01e-4);
        assert!((c.radial_displacement(1.0) - 9.84e-5).abs() < 0.01e-5);
        assert!((c.mean_pressure() + 5.75e6).abs() < 0.01e6);
        assert!((c.sigma_z() - 4.31e6).abs() < 0.01e6);
    }
}
