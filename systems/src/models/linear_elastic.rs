//! Small-strain linear elasticity (paper step 7, a solid's stress from its deformation):
//! σ = λ tr(ε) I + 2μ ε with ε = ½(F + Fᵀ) − I; ψ = ½λ tr(ε)² + μ ε:ε per unit initial volume.

use super::{ConstitutiveModel, check_elastic_constants, lame, update_stress_pointwise};
use crate::eos::{SolidEos, SolidEosKind};
use crate::law_params::{ParamError, parse_params};
use crate::pointwise_stress::{PointState, PointwiseStress};
use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use mpmice_engine::components::Particles;
use mpmice_engine::par::sum_by;
use mpmice_engine::scene::{LawSpec, MaterialSpec};
use serde::{Deserialize, Serialize};

/// The registered name.
pub const NAME: &str = "linear_elastic";

/// The parameters of `model = { type = "linear_elastic", youngs_modulus = ..., poisson_ratio = ... }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearElasticParams {
    /// Young's modulus E (Pa), > 0.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν in (−1, 0.5).
    pub poisson_ratio: f64,
}

impl LinearElasticParams {
    /// The scene spec selecting this model with these parameters.
    pub fn spec(&self) -> LawSpec {
        LawSpec::with_params(NAME, self)
    }
}

/// Linear elastic parameters.
#[derive(Component, Clone, Debug)]
pub struct LinearElastic {
    /// First Lamé parameter λ (Pa).
    pub lambda: f64,
    /// Shear modulus μ (Pa).
    pub mu: f64,
}

impl LinearElastic {
    /// The model of `material` from its parameter table ([`LinearElasticParams`]), checked.
    pub fn from_params(_material: &MaterialSpec, params: &toml::Table) -> Result<Self, ParamError> {
        let LinearElasticParams {
            youngs_modulus,
            poisson_ratio,
        } = parse_params(params)?;
        check_elastic_constants(youngs_modulus, poisson_ratio)?;
        Ok(Self::new(youngs_modulus, poisson_ratio))
    }

    /// From Young's modulus E (Pa) and Poisson's ratio ν.
    pub fn new(youngs: f64, poisson: f64) -> Self {
        let (lambda, mu) = lame(youngs, poisson);
        Self { lambda, mu }
    }

    /// Cauchy stress of one particle, σ = λ tr(ε) I + 2μ ε.
    #[inline]
    pub fn stress(&self, f: &DMat3) -> DMat3 {
        self.stress_of(&SmallStrain::of(f))
    }

    /// σ = λ tr(ε) I + 2μ ε from the strain's components.
    #[inline(always)]
    fn stress_of(&self, e: &SmallStrain) -> DMat3 {
        let (diag, shear) = (self.lambda * e.trace(), 2.0 * self.mu);
        // (0 + 2μ ε_ij off the diagonal: the sum the matrix form λ tr(ε) I + 2μ ε gives,
        // which turns a −0 shear into +0)
        DMat3::from_cols(
            DVec3::new(diag + e.xx * shear, 0.0 + e.xy * shear, 0.0 + e.xz * shear),
            DVec3::new(0.0 + e.xy * shear, diag + e.yy * shear, 0.0 + e.yz * shear),
            DVec3::new(0.0 + e.xz * shear, 0.0 + e.yz * shear, diag + e.zz * shear),
        )
    }

    /// ψ = ½λ tr(ε)² + μ ε:ε from the strain's components.
    #[inline(always)]
    fn energy_of(&self, e: &SmallStrain) -> f64 {
        let tr = e.trace();
        let ee = e.xx * e.xx
            + e.yy * e.yy
            + e.zz * e.zz
            + 2.0 * (e.xy * e.xy + e.xz * e.xz + e.yz * e.yz);
        0.5 * self.lambda * tr * tr + self.mu * ee
    }
}

/// The small strain ε = sym(F) − I by its six components: ε_ii = F_ii − 1,
/// ε_ij = ½(F_ij + F_ji).
struct SmallStrain {
    xx: f64,
    yy: f64,
    zz: f64,
    xy: f64,
    xz: f64,
    yz: f64,
}

impl SmallStrain {
    #[inline(always)]
    fn of(f: &DMat3) -> Self {
        let (a, b, c) = (f.x_axis, f.y_axis, f.z_axis);
        Self {
            xx: a.x - 1.0,
            yy: b.y - 1.0,
            zz: c.z - 1.0,
            xy: 0.5 * (a.y + b.x),
            xz: 0.5 * (a.z + c.x),
            yz: 0.5 * (b.z + c.y),
        }
    }

    /// tr ε.
    #[inline(always)]
    fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }
}

impl PointwiseStress for LinearElastic {
    #[inline(always)]
    fn stress_at(&self, s: PointState) -> DMat3 {
        self.stress(s.def_grad)
    }

    const HAS_STRAIN_ENERGY: bool = true;

    #[inline(always)]
    fn energy_density(&self, f: &DMat3) -> f64 {
        self.energy_of(&SmallStrain::of(f))
    }

    /// One strain for both: ψ is still its own formula of ε, not ½ σ:ε.
    #[inline(always)]
    fn stress_and_energy_at(&self, s: PointState) -> (DMat3, f64) {
        let strain = SmallStrain::of(s.def_grad);
        (self.stress_of(&strain), self.energy_of(&strain))
    }
}

impl ConstitutiveModel for LinearElastic {
    fn update_stress(&mut self, p: &mut Particles, dt: f64) {
        update_stress_pointwise(self, p, dt);
    }

    fn wave_speed(&self, density: f64) -> f64 {
        ((self.lambda + 2.0 * self.mu) / density).sqrt()
    }

    fn eos(&self) -> SolidEos {
        // density0 is filled in by the setup from the material's density.
        SolidEos {
            kind: SolidEosKind::Linear,
            bulk_modulus: self.lambda + 2.0 * self.mu / 3.0,
            density0: 0.0,
            modified: false,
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

    /// Deformation gradients near I with every entry perturbed (3D), a plane-strain one as the
    /// particle update passes it (D×D block, identity outside), and one with a −0 shear.
    fn samples() -> [DMat3; 3] {
        let h = DMat3::from_cols_array(&[3e-3, -1e-3, 2e-4, 5e-4, -2e-3, 7e-4, -4e-4, 1e-4, 1e-3]);
        let plane = DMat3::from_cols(
            DVec3::new(1.002, 3e-4, 0.0),
            DVec3::new(-1e-4, 0.999, 0.0),
            DVec3::Z,
        );
        let neg_zero_shear = DMat3::from_cols(
            DVec3::new(1.001, -0.0, 0.0),
            DVec3::new(-0.0, 1.0, 0.0),
            DVec3::Z,
        );
        [DMat3::IDENTITY + h, plane, neg_zero_shear]
    }

    #[test]
    fn stress_and_energy_together_equal_each_alone_bitwise() {
        let law = LinearElastic::new(2.0e11, 0.3);
        for f in samples() {
            let s = PointState {
                def_grad: &f,
                vel_grad: &DMat3::ZERO,
                stress: &DMat3::ZERO,
                dt: 0.0,
            };
            let (sigma, psi) = law.stress_and_energy_at(s);
            let bits = |m: DMat3| m.to_cols_array().map(f64::to_bits);
            assert_eq!(bits(sigma), bits(law.stress_at(s)), "σ of {f}");
            assert_eq!(psi.to_bits(), law.energy_density(&f).to_bits(), "ψ of {f}");
        }
    }

    #[test]
    fn stress_and_energy_are_lames_law_and_its_energy() {
        let law = LinearElastic::new(2.0e11, 0.3);
        for f in samples() {
            // ε, σ = λ tr ε I + 2μ ε and ψ = ½ σ:ε written with matrix operations
            let eps = (f + f.transpose()) * 0.5 - DMat3::IDENTITY;
            let tr = eps.col(0).x + eps.col(1).y + eps.col(2).z;
            let sigma = DMat3::from_diagonal(DVec3::splat(law.lambda * tr)) + eps * (2.0 * law.mu);
            let work: f64 = (0..3).map(|c| sigma.col(c).dot(eps.col(c))).sum();
            // bitwise: the component form sums in the matrix form's order
            let bits = |m: DMat3| m.to_cols_array().map(f64::to_bits);
            assert_eq!(bits(law.stress(&f)), bits(sigma), "σ of {f}");
            let psi = law.energy_density(&f);
            assert!(
                (psi - 0.5 * work).abs() <= 1e-12 * psi.abs().max(1.0),
                "{psi} vs {}",
                0.5 * work
            );
        }
    }
}
