//! Small-strain linear elasticity (paper step 7, a solid's stress from its deformation):
//! σ = λ tr(ε) I + 2μ ε with ε = ½(F + Fᵀ) − I; ψ = ½λ tr(ε)² + μ ε:ε per unit initial volume.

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

    /// Small strain ε = sym(F) − I.
    #[inline]
    fn strain(f: &DMat3) -> DMat3 {
        (*f + f.transpose()) * 0.5 - DMat3::IDENTITY
    }

    /// Cauchy stress of one particle.
    #[inline]
    pub fn stress(&self, f: &DMat3) -> DMat3 {
        let eps = Self::strain(f);
        let tr = eps.x_axis.x + eps.y_axis.y + eps.z_axis.z;
        DMat3::from_diagonal(glam::DVec3::splat(self.lambda * tr)) + eps * (2.0 * self.mu)
    }
}

impl PointwiseStress for LinearElastic {
    #[inline(always)]
    fn stress_at(&self, s: PointState) -> DMat3 {
        self.stress(s.def_grad)
    }

    const HAS_STRAIN_ENERGY: bool = true;

    /// ψ = ½λ tr(ε)² + μ ε:ε, ε = sym(F) − I, written out (ε_ii = F_ii − 1, ε_ij = ½(F_ij + F_ji)).
    #[inline(always)]
    fn energy_density(&self, f: &DMat3) -> f64 {
        let (a, b, c) = (f.x_axis, f.y_axis, f.z_axis);
        let (exx, eyy, ezz) = (a.x - 1.0, b.y - 1.0, c.z - 1.0);
        let (exy, exz, eyz) = (0.5 * (a.y + b.x), 0.5 * (a.z + c.x), 0.5 * (b.z + c.y));
        let tr = exx + eyy + ezz;
        let ee = exx * exx + eyy * eyy + ezz * ezz + 2.0 * (exy * exy + exz * exz + eyz * eyz);
        0.5 * self.lambda * tr * tr + self.mu * ee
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
