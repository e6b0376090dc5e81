//! Compressible neo-Hookean solid (the model of the paper's pressurized cylinder, §3), with a
//! decoupled volumetric/deviatoric energy as in the reference implementation:
//!
//! ψ(F) = ½K[½(J² − 1) − ln J] + ½μ(tr b̄ − 3),  b̄ = J^(−2/3) F Fᵀ,
//! σ = ½K(J − 1/J) I + (μ/J) dev(b̄).
//!
//! Its volumetric part p = −½K(J − 1/J) (relative to p_ref) is the equilibration EOS
//! ([`SolidEosKind::NeoHookean`](crate::eos::SolidEosKind::NeoHookean)).

use super::{ConstitutiveModel, check_elastic_constants, lame, update_stress_pointwise};
use crate::eos::{SolidEos, SolidEosKind};
use crate::law_params::{ParamError, parse_params};
use crate::pointwise_stress::{PointState, PointwiseStress};
use bevy_ecs::prelude::*;
use glam::DMat3;
use mpmice_engine::components::Particles;
use mpmice_engine::par::sum_by;
use mpmice_engine::scene::{LawSpec, MaterialSpec};
use serde::{Deserialize, Serialize};

/// The registered name.
pub const NAME: &str = "neo_hookean";

/// The parameters of `model = { type = "neo_hookean", youngs_modulus = ..., poisson_ratio = ..., modified_eos = false }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeoHookeanParams {
    /// Young's modulus E (Pa), > 0.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν in (−1, 0.5).
    pub poisson_ratio: f64,
    /// Use the tension-safe equilibration EOS p = p_ref (ρ/ρ₀)^(K/p_ref) below ρ₀.
    #[serde(default)]
    pub modified_eos: bool,
}

impl NeoHookeanParams {
    /// The scene spec selecting this model with these parameters.
    pub fn spec(&self) -> LawSpec {
        LawSpec::with_params(NAME, self)
    }
}

/// Neo-Hookean parameters.
#[derive(Component, Clone, Debug)]
pub struct NeoHookean {
    /// Bulk modulus K (Pa).
    pub bulk: f64,
    /// Shear modulus μ (Pa).
    pub shear: f64,
    /// Reference density ρ₀ (kg/m³).
    pub density0: f64,
    /// Use the tension-safe equilibration EOS.
    pub modified_eos: bool,
}

impl NeoHookean {
    /// The model of `material` from its parameter table ([`NeoHookeanParams`]), checked.
    pub fn from_params(material: &MaterialSpec, params: &toml::Table) -> Result<Self, ParamError> {
        let NeoHookeanParams {
            youngs_modulus,
            poisson_ratio,
            modified_eos,
        } = parse_params(params)?;
        check_elastic_constants(youngs_modulus, poisson_ratio)?;
        Ok(Self::new(
            youngs_modulus,
            poisson_ratio,
            material.density,
            modified_eos,
        ))
    }

    /// From Young's modulus, Poisson's ratio and reference density.
    pub fn new(youngs: f64, poisson: f64, density0: f64, modified_eos: bool) -> Self {
        let (lambda, mu) = lame(youngs, poisson);
        Self {
            bulk: lambda + 2.0 * mu / 3.0,
            shear: mu,
            density0,
            modified_eos,
        }
    }

    /// Cauchy stress for deformation gradient F (requires J > 0; J ≤ 0 gives NaN, which the
    /// diagnostics report).
    #[inline]
    pub fn stress(&self, f: &DMat3) -> DMat3 {
        let j = f.determinant();
        let b = *f * f.transpose();
        let bbar = b * j.powf(-2.0 / 3.0);
        let tr = bbar.x_axis.x + bbar.y_axis.y + bbar.z_axis.z;
        let dev = bbar - DMat3::from_diagonal(glam::DVec3::splat(tr / 3.0));
        let vol = 0.5 * self.bulk * (j - 1.0 / j);
        DMat3::from_diagonal(glam::DVec3::splat(vol)) + dev * (self.shear / j)
    }

    /// Strain-energy density per unit reference volume, written in the displacement gradient
    /// H = F − I so that it is O(|H|²) to round-off: with F itself, tr b̄ − 3 and
    /// ½(J² − 1) − ln J lose their first-order terms to cancellation and leave ~1e-16 μ per
    /// unit volume at rest, which the solid energy budget took for energy growth (a steel disk
    /// at rest in water, 1.9e-8 J of "strain" at J − 1 = 8e-16). Here
    /// J − 1 = tr H + ½((tr H)² − tr H²) + det H,
    /// ½(J² − 1) − ln J = (J − 1) + ½(J − 1)² − ln(1 + (J − 1)), and
    /// tr b̄ − 3 = J^(−2/3) [(2 tr H + |H|²) − 3 (J^(2/3) − 1)].
    #[inline]
    pub fn energy_density(&self, f: &DMat3) -> f64 {
        let h = *f - DMat3::IDENTITY;
        let tr_h = h.x_axis.x + h.y_axis.y + h.z_axis.z;
        let tr_h2 = (h * h).x_axis.x + (h * h).y_axis.y + (h * h).z_axis.z;
        let norm2 =
            h.x_axis.length_squared() + h.y_axis.length_squared() + h.z_axis.length_squared();
        let j1 = tr_h + 0.5 * (tr_h * tr_h - tr_h2) + h.determinant();
        let ln_j = j1.ln_1p();
        let volumetric = j1 + 0.5 * j1 * j1 - ln_j;
        let j23_m1 = (2.0 / 3.0 * ln_j).exp_m1();
        let isochoric = (2.0 * tr_h + norm2 - 3.0 * j23_m1) / (1.0 + j23_m1);
        0.5 * self.bulk * volumetric + 0.5 * self.shear * isochoric
    }
}

impl PointwiseStress for NeoHookean {
    #[inline(always)]
    fn stress_at(&self, s: PointState) -> DMat3 {
        self.stress(s.def_grad)
    }

    const HAS_STRAIN_ENERGY: bool = true;

    #[inline(always)]
    fn energy_density(&self, f: &DMat3) -> f64 {
        NeoHookean::energy_density(self, f)
    }
}

impl ConstitutiveModel for NeoHookean {
    fn update_stress(&mut self, p: &mut Particles, dt: f64) {
        update_stress_pointwise(self, p, dt);
    }

    fn wave_speed(&self, density: f64) -> f64 {
        ((self.bulk + 4.0 * self.shear / 3.0) / density).sqrt()
    }

    fn eos(&self) -> SolidEos {
        SolidEos {
            kind: SolidEosKind::NeoHookean,
            bulk_modulus: self.bulk,
            density0: self.density0,
            modified: self.modified_eos,
        }
    }

    fn strain_energy(&self, p: &Particles) -> Option<f64> {
        Some(sum_by(p.len(), |i| {
            p.vol0[i] * self.energy_density(&p.def_grad[i])
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Near F = I the energy is the linear-elastic ½λ tr(ε)² + μ ε:ε (λ = K − ⅔μ) of the
    /// small strain ε = sym H, to O(|H|³) plus the round-off of the cancelled first-order
    /// terms, ~1e-16 μ |H|. The form in F itself had a round-off floor of ~1e-16 μ whatever
    /// |H| (it failed this already at |H| = 1e-6, off by 4e-5 relative).
    #[test]
    fn energy_is_quadratic_in_small_strains_to_round_off() {
        let (bulk, shear) = (117e9, 43.8e9);
        let e = 9.0 * bulk * shear / (3.0 * bulk + shear);
        let nu = (3.0 * bulk - 2.0 * shear) / (2.0 * (3.0 * bulk + shear));
        let m = NeoHookean::new(e, nu, 8900.0, false);
        let dir = DMat3::from_cols(
            DVec3::new(0.7, 0.2, -0.1),
            DVec3::new(-0.4, -0.3, 0.25),
            DVec3::new(0.15, 0.05, 0.5),
        );
        let lambda = m.bulk - 2.0 / 3.0 * m.shear;
        for scale in [1e-6, 1e-9, 1e-12] {
            let h = dir * scale;
            let eps = (h + h.transpose()) * 0.5;
            let tr = eps.x_axis.x + eps.y_axis.y + eps.z_axis.z;
            let eps2 = eps.x_axis.length_squared()
                + eps.y_axis.length_squared()
                + eps.z_axis.length_squared();
            let linear = 0.5 * lambda * tr * tr + m.shear * eps2;
            let psi = m.energy_density(&(DMat3::IDENTITY + h));
            let tol = 10.0 * scale * linear + 1e-14 * m.shear * scale;
            assert!(
                (psi - linear).abs() < tol,
                "|H| ~ {scale:e}: ψ {psi:e} vs {linear:e} (tolerance {tol:e})"
            );
        }
        assert_eq!(m.energy_density(&DMat3::IDENTITY), 0.0);
    }

    #[test]
    fn stress_is_the_derivative_of_the_energy() {
        // Kirchhoff stress τ = Jσ = (∂ψ/∂F) Fᵀ: check one component by finite differences.
        let m = NeoHookean::new(1e3, 0.3, 1.0, false);
        let f = DMat3::from_cols(
            DVec3::new(1.1, 0.05, 0.0),
            DVec3::new(-0.02, 0.95, 0.01),
            DVec3::new(0.0, 0.03, 1.02),
        );
        let sigma = m.stress(&f);
        let tau = sigma * f.determinant();
        let h = 1e-6;
        let mut dpsi = DMat3::ZERO;
        for c in 0..3 {
            for r in 0..3 {
                let mut fp = f;
                let mut fm = f;
                fp.col_mut(c)[r] += h;
                fm.col_mut(c)[r] -= h;
                dpsi.col_mut(c)[r] = (m.energy_density(&fp) - m.energy_density(&fm)) / (2.0 * h);
            }
        }
        let tau_fd = dpsi * f.transpose();
        for c in 0..3 {
            for r in 0..3 {
                assert!(
                    (tau_fd.col(c)[r] - tau.col(c)[r]).abs() < 1e-4,
                    "{r}{c}: {} vs {}",
                    tau_fd.col(c)[r],
                    tau.col(c)[r]
                );
            }
        }
    }
}
