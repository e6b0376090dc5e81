//! Equations of state of the fluids (paper §2.2, Eq. 4) and the per-material volumetric EOS
//! used by the equilibrium-pressure step (step 2).
//!
//! PLACEHOLDER written by helper "ice" against the agreed kernel API so that the pipeline
//! compiles and runs; the "ice-kernels" branch owns this file and replaces it on merge.

use crate::models::SolidEos;
use mpmice_engine::scene::EosSpec;

/// Most materials a cell-local kernel handles (stack arrays).
pub const MAX_MATERIALS: usize = 8;

/// A fluid equation of state p(ρ, T).
#[derive(bevy_ecs::component::Component, Clone, Copy, Debug, PartialEq)]
pub enum FluidEos {
    /// p = (γ−1) ρ c_v T.
    IdealGas {
        /// γ > 1.
        gamma: f64,
        /// c_v (J/(kg·K)).
        cv: f64,
    },
    /// p = (γ−1) ρ c_v T − p∞.
    StiffenedGas {
        /// γ > 1.
        gamma: f64,
        /// p∞ ≥ 0 (Pa).
        p_inf: f64,
        /// c_v (J/(kg·K)).
        cv: f64,
    },
}

impl FluidEos {
    /// From the scene's EOS and the material's c_v.
    pub fn from_spec(spec: &EosSpec, cv: f64) -> Self {
        match *spec {
            EosSpec::IdealGas { gamma } => FluidEos::IdealGas { gamma, cv },
            EosSpec::StiffenedGas { gamma, p_inf } => FluidEos::StiffenedGas { gamma, p_inf, cv },
        }
    }
    fn parts(&self) -> (f64, f64, f64) {
        match *self {
            FluidEos::IdealGas { gamma, cv } => (gamma, 0.0, cv),
            FluidEos::StiffenedGas { gamma, p_inf, cv } => (gamma, p_inf, cv),
        }
    }
    /// p(ρ, T).
    pub fn pressure(&self, rho: f64, temp: f64) -> f64 {
        let (g, pi, cv) = self.parts();
        (g - 1.0) * rho * cv * temp - pi
    }
    /// ∂p/∂ρ at constant T.
    pub fn dp_drho(&self, _rho: f64, temp: f64) -> f64 {
        let (g, _, cv) = self.parts();
        (g - 1.0) * cv * temp
    }
    /// ρ(p, T).
    pub fn density(&self, p: f64, temp: f64) -> f64 {
        let (g, pi, cv) = self.parts();
        (p + pi) / ((g - 1.0) * cv * temp)
    }
    /// c².
    pub fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        let (g, pi, _) = self.parts();
        g * (self.pressure(rho, temp) + pi) / rho
    }
    /// α = 1/T.
    pub fn thermal_expansivity(&self, _rho: f64, temp: f64) -> f64 {
        1.0 / temp
    }
    /// e(ρ, T).
    pub fn internal_energy(&self, rho: f64, temp: f64) -> f64 {
        let (_, pi, cv) = self.parts();
        cv * temp + pi / rho
    }
    /// T(ρ, e).
    pub fn temperature(&self, rho: f64, e: f64) -> f64 {
        let (_, pi, cv) = self.parts();
        (e - pi / rho) / cv
    }
    /// c_v.
    pub fn cv(&self) -> f64 {
        self.parts().2
    }
}

/// Any material's volumetric EOS as the equilibration needs it.
#[derive(Clone, Copy, Debug)]
pub enum MaterialEos {
    /// A fluid.
    Fluid(FluidEos),
    /// A solid's volumetric law.
    Solid(SolidEos),
}

impl MaterialEos {
    /// (p, ∂p/∂ρ).
    pub fn pressure(&self, rho: f64, temp: f64, p_ref: f64) -> (f64, f64) {
        match self {
            MaterialEos::Fluid(f) => (f.pressure(rho, temp), f.dp_drho(rho, temp)),
            MaterialEos::Solid(s) => s.pressure(rho, p_ref),
        }
    }
    /// ρ(p, T).
    pub fn density(&self, p: f64, temp: f64, p_ref: f64) -> f64 {
        match self {
            MaterialEos::Fluid(f) => f.density(p, temp),
            MaterialEos::Solid(s) => s.density(p, p_ref),
        }
    }
    /// c².
    pub fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        match self {
            MaterialEos::Fluid(f) => f.sound_speed_sq(rho, temp),
            MaterialEos::Solid(s) => s.bulk_modulus / rho,
        }
    }
}
