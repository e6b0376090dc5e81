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

    /// Strain-energy density per unit reference volume.
    #[inline]
    pub fn energy_density(&self, f: &DMat3) -> f64 {
        let j = f.determinant();
        let b = *f * f.transpose();
        let tr = (b.x_axis.x + b.y_axis.y + b.z_axis.z) * j.powf(-2.0 / 3.0);
        0.5 * self.bulk * (0.5 * (j * j - 1.0) - j.ln()) + 0.5 * self.shear * (tr - 3.0)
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
