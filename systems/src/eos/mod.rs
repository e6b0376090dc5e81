//! Equations of state, shared by both halves of the method: the fluid EOSs of ICE
//! ([`FluidEos`]), the volumetric EOS each MPM solid's model supplies ([`SolidEos`]), and
//! [`MaterialEos`], either kind as the equilibration-pressure step (paper step 2, the
//! condition Σθ = 1) asks every material in a cell.

pub mod fluid;
pub mod ideal_gas;
pub mod solid;
pub mod stiffened_gas;

pub use fluid::{FluidEos, FluidEosLaw};
pub use solid::{SolidEos, SolidEosKind};

/// Any material's volumetric EOS as the equilibration needs it.
#[derive(Clone, Debug)]
pub enum MaterialEos {
    /// An ICE fluid.
    Fluid(FluidEos),
    /// An MPM solid (isothermal; T is ignored).
    Solid(SolidEos),
}

impl MaterialEos {
    /// (p, ∂p/∂ρ) at micro-density ρ and temperature T (absolute pressure, Pa).
    #[inline]
    pub fn pressure(&self, rho: f64, temp: f64, p_ref: f64) -> (f64, f64) {
        match self {
            MaterialEos::Fluid(f) => (f.pressure(rho, temp), f.dp_drho(rho, temp)),
            MaterialEos::Solid(s) => s.pressure(rho, p_ref),
        }
    }

    /// Micro-density ρ at absolute pressure p and temperature T.
    #[inline]
    pub fn density(&self, p: f64, temp: f64, p_ref: f64) -> f64 {
        match self {
            MaterialEos::Fluid(f) => f.density(p, temp),
            MaterialEos::Solid(s) => s.density(p, p_ref),
        }
    }

    /// Squared sound speed c² (m²/s²): adiabatic for fluids, K/ρ for solids (as the reference).
    #[inline]
    pub fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        match self {
            MaterialEos::Fluid(f) => f.sound_speed_sq(rho, temp),
            MaterialEos::Solid(s) => s.sound_speed_sq(rho),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn material_eos_dispatches_to_its_law() {
        let g = FluidEos::IdealGas {
            gamma: 1.4,
            cv: 717.5,
        };
        let m = MaterialEos::Fluid(g.clone());
        let (p, d) = m.pressure(1.2, 300.0, 101325.0);
        assert_eq!(p, g.pressure(1.2, 300.0));
        assert_eq!(d, g.dp_drho(1.2, 300.0));
        assert_eq!(m.density(p, 300.0, 101325.0), g.density(p, 300.0));
        let s = SolidEos {
            kind: SolidEosKind::Linear,
            bulk_modulus: 1.6e11,
            density0: 7850.0,
            modified: false,
        };
        let ms = MaterialEos::Solid(s);
        let rho = ms.density(1e8, 300.0, 101325.0);
        assert!((ms.pressure(rho, 300.0, 101325.0).0 - 1e8).abs() < 1e-4);
        assert_eq!(ms.sound_speed_sq(rho, 300.0), 1.6e11 / rho);
    }
}
