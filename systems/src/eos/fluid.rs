//! Equations of state of the ICE fluids (paper §2.2, "closed by an equation of state").
//! Built in (each parsed and checked in its own file, [`super::ideal_gas`] and
//! [`super::stiffened_gas`]):
//! * ideal gas: p = (γ − 1) ρ c_v T, e = c_v T;
//! * stiffened gas: p = (γ − 1) ρ c_v T − p∞, e = c_v T + p∞/ρ, so that
//!   p = (γ − 1) ρ e − γ p∞ (the usual stiffened-gas form).
//!
//! Both give c² = γ(γ − 1) c_v T = γ (p + p∞)/ρ and α = 1/T. Pressures are absolute (Pa),
//! densities are micro-densities (kg/m³), temperatures in K, e in J/kg.
//!
//! Any other fluid EOS is a [`FluidEosLaw`] registered by name with
//! [`ModelRegistry::register_fluid_eos`](crate::models::ModelRegistry::register_fluid_eos)
//! (`tests/custom_eos.rs` adds one); it enters the kernels as [`FluidEos::Custom`]. The two
//! built-in laws stay enum variants so the per-cell kernels call them without dynamic
//! dispatch and the all-ideal-gas closed forms can recognise them.
//! A registered law takes part in every step except the isentropic step-11 volume for
//! |ΔP| > 1 % of p (its isentropes are not known): it keeps the linearised volume there.

use std::fmt::Debug;
use std::sync::Arc;

/// A fluid equation of state added from outside the crate: everything the ICE steps ask of
/// a fluid's EOS. ρ is the micro-density, T the temperature, e the specific internal energy.
pub trait FluidEosLaw: Debug + Send + Sync + 'static {
    /// Pressure p(ρ, T) (Pa, absolute).
    fn pressure(&self, rho: f64, temp: f64) -> f64;
    /// ∂p/∂ρ at constant T (the Newton derivative of the equilibration).
    fn dp_drho(&self, rho: f64, temp: f64) -> f64;
    /// ρ(p, T), the inverse of [`FluidEosLaw::pressure`] at fixed T.
    fn density(&self, p: f64, temp: f64) -> f64;
    /// Adiabatic sound speed squared c² = ∂p/∂ρ|_e + (p/ρ²) ∂p/∂e|_ρ (m²/s²).
    fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64;
    /// Constant-pressure thermal expansivity α = −(1/ρ) ∂ρ/∂T|_p (1/K).
    fn thermal_expansivity(&self, rho: f64, temp: f64) -> f64;
    /// Specific internal energy e(ρ, T) (J/kg).
    fn internal_energy(&self, rho: f64, temp: f64) -> f64;
    /// T(ρ, e), the inverse of [`FluidEosLaw::internal_energy`].
    fn temperature(&self, rho: f64, e: f64) -> f64;
    /// Specific heat at constant volume c_v (J/(kg·K)); ICE carries M c_v T as the thermal
    /// energy of the material.
    fn cv(&self) -> f64;
}

/// Equation of state of a fluid material (a component on the material entity).
#[derive(bevy_ecs::component::Component, Clone, Debug)]
pub enum FluidEos {
    /// p = (γ − 1) ρ c_v T.
    IdealGas {
        /// Ratio of specific heats γ > 1.
        gamma: f64,
        /// Specific heat at constant volume c_v (J/(kg·K)).
        cv: f64,
    },
    /// p = (γ − 1) ρ c_v T − p∞, with e = c_v T + p∞/ρ.
    StiffenedGas {
        /// γ > 1.
        gamma: f64,
        /// Stiffening pressure p∞ ≥ 0 (Pa).
        p_inf: f64,
        /// Specific heat at constant volume c_v (J/(kg·K)).
        cv: f64,
    },
    /// A law registered at run time.
    Custom(Arc<dyn FluidEosLaw>),
}

impl PartialEq for FluidEos {
    /// Built-in laws compare by their constants, a registered law by identity.
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (FluidEos::Custom(a), FluidEos::Custom(b)) => Arc::ptr_eq(a, b),
            (FluidEos::Custom(_), _) | (_, FluidEos::Custom(_)) => false,
            _ => self.stiffened_form().ok() == other.stiffened_form().ok(),
        }
    }
}

impl FluidEos {
    /// A built-in law as the stiffened-gas constants (γ, p∞, c_v) (p∞ = 0 for an ideal gas),
    /// or the registered law.
    #[inline]
    fn stiffened_form(&self) -> Result<(f64, f64, f64), &dyn FluidEosLaw> {
        match self {
            FluidEos::IdealGas { gamma, cv } => Ok((*gamma, 0.0, *cv)),
            FluidEos::StiffenedGas { gamma, p_inf, cv } => Ok((*gamma, *p_inf, *cv)),
            FluidEos::Custom(law) => Err(law.as_ref()),
        }
    }

    /// (γ, p∞) of a built-in law (p∞ = 0 for an ideal gas), whose isentropes are
    /// V ∝ (p + p∞)^(−1/γ); `None` for a registered law.
    #[inline]
    pub fn stiffened_constants(&self) -> Option<(f64, f64)> {
        self.stiffened_form()
            .ok()
            .map(|(gamma, p_inf, _)| (gamma, p_inf))
    }

    /// p∞ of a built-in law (0 for an ideal gas and for a registered law, whose energy the
    /// density-dependent paths of steps 9 and 12 then treat as e = c_v T).
    #[inline]
    pub fn p_inf(&self) -> f64 {
        self.stiffened_constants().map_or(0.0, |(_, p_inf)| p_inf)
    }

    /// Pressure p(ρ, T) = (γ − 1) ρ c_v T − p∞ (Pa).
    #[inline]
    pub fn pressure(&self, rho: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok((g, p_inf, cv)) => (g - 1.0) * rho * cv * temp - p_inf,
            Err(law) => law.pressure(rho, temp),
        }
    }

    /// ∂p/∂ρ at constant T = (γ − 1) c_v T (the Newton derivative of the equilibration).
    #[inline]
    pub fn dp_drho(&self, rho: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok((g, _, cv)) => (g - 1.0) * cv * temp,
            Err(law) => law.dp_drho(rho, temp),
        }
    }

    /// ρ(p, T) = (p + p∞)/((γ − 1) c_v T), inverse of [`FluidEos::pressure`].
    #[inline]
    pub fn density(&self, p: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok((g, p_inf, cv)) => (p + p_inf) / ((g - 1.0) * cv * temp),
            Err(law) => law.density(p, temp),
        }
    }

    /// Adiabatic sound speed squared c² = ∂p/∂ρ|_e + (p/ρ²) ∂p/∂e|_ρ. With
    /// p = (γ − 1)ρe − γp∞: c² = (γ − 1)(e + p/ρ) = γ(γ − 1) c_v T.
    #[inline]
    pub fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok((g, _, _)) => {
                let e = self.internal_energy(rho, temp);
                let p = self.pressure(rho, temp);
                let dp_drho_e = (g - 1.0) * e;
                let dp_de = (g - 1.0) * rho;
                dp_drho_e + p / (rho * rho) * dp_de
            }
            Err(law) => law.sound_speed_sq(rho, temp),
        }
    }

    /// Constant-pressure thermal expansivity α = −(1/ρ) ∂ρ/∂T|_p = 1/T (step 11).
    #[inline]
    pub fn thermal_expansivity(&self, rho: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok(_) => 1.0 / temp,
            Err(law) => law.thermal_expansivity(rho, temp),
        }
    }

    /// Specific internal energy e(ρ, T) = c_v T + p∞/ρ (J/kg).
    #[inline]
    pub fn internal_energy(&self, rho: f64, temp: f64) -> f64 {
        match self.stiffened_form() {
            Ok((_, p_inf, cv)) => cv * temp + p_inf / rho,
            Err(law) => law.internal_energy(rho, temp),
        }
    }

    /// Temperature T(ρ, e) = (e − p∞/ρ)/c_v, inverse of [`FluidEos::internal_energy`].
    #[inline]
    pub fn temperature(&self, rho: f64, e: f64) -> f64 {
        match self.stiffened_form() {
            Ok((_, p_inf, cv)) => (e - p_inf / rho) / cv,
            Err(law) => law.temperature(rho, e),
        }
    }

    /// Specific heat at constant volume c_v (J/(kg·K)).
    #[inline]
    pub fn cv(&self) -> f64 {
        match self.stiffened_form() {
            Ok((_, _, cv)) => cv,
            Err(law) => law.cv(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p_inf(eos: &FluidEos) -> f64 {
        eos.stiffened_form().unwrap().1
    }

    fn fluids() -> [FluidEos; 4] {
        [
            FluidEos::IdealGas {
                gamma: 1.4,
                cv: 717.5,
            },
            FluidEos::IdealGas {
                gamma: 5.0 / 3.0,
                cv: 3115.6,
            },
            FluidEos::StiffenedGas {
                gamma: 4.4,
                p_inf: 6.0e8,
                cv: 1816.0,
            },
            FluidEos::StiffenedGas {
                gamma: 1.9,
                p_inf: 3.4e8,
                cv: 4180.0,
            },
        ]
    }

    #[test]
    fn pressure_density_round_trip() {
        for eos in fluids() {
            for temp in [50.0, 300.0, 2500.0] {
                for p in [1.0, 1e3, 101325.0, 1e7, 1e10] {
                    let rho = eos.density(p, temp);
                    assert!(rho > 0.0);
                    let p2 = eos.pressure(rho, temp);
                    assert!(
                        (p2 - p).abs() <= 1e-12 * (p + p_inf(&eos)),
                        "{eos:?} T={temp} p={p} p2={p2}"
                    );
                }
            }
        }
    }

    #[test]
    fn dp_drho_matches_finite_difference() {
        for eos in fluids() {
            for (rho, temp) in [(0.1, 300.0), (1.2, 300.0), (1000.0, 350.0), (50.0, 1000.0)] {
                let h = 1e-6 * rho;
                let fd = (eos.pressure(rho + h, temp) - eos.pressure(rho - h, temp)) / (2.0 * h);
                let an = eos.dp_drho(rho, temp);
                assert!((fd - an).abs() <= 1e-6 * an, "{eos:?} {fd} {an}");
            }
        }
    }

    #[test]
    fn ideal_gas_sound_speed_is_gamma_gamma_minus_one_cv_t() {
        let (gamma, cv, temp) = (1.4, 717.5, 300.0);
        let eos = FluidEos::IdealGas { gamma, cv };
        let rho = eos.density(101325.0, temp);
        let c2 = eos.sound_speed_sq(rho, temp);
        let expect = gamma * (gamma - 1.0) * cv * temp;
        assert!((c2 - expect).abs() <= 1e-12 * expect, "{c2} {expect}");
        // Also γp/ρ.
        assert!((c2 - gamma * 101325.0 / rho).abs() <= 1e-10 * c2);
        // Air at 300 K: ≈ 347 m/s.
        assert!((c2.sqrt() - 347.2).abs() < 0.5, "{}", c2.sqrt());
    }

    #[test]
    fn sound_speed_matches_isentropic_finite_difference() {
        // c² = ∂p/∂ρ at constant entropy: along de = (p/ρ²) dρ.
        for eos in fluids() {
            let (rho, temp) = (if p_inf(&eos) > 0.0 { 1000.0 } else { 1.2 }, 300.0);
            let e0 = eos.internal_energy(rho, temp);
            let p0 = eos.pressure(rho, temp);
            let h = 1e-5 * rho;
            let p_at = |r: f64| {
                // Second-order isentrope step from (rho, e0): e(r) ≈ e0 + p0/ρ0² (r − ρ0).
                let e = e0 + p0 / (rho * rho) * (r - rho);
                let t = eos.temperature(r, e);
                eos.pressure(r, t)
            };
            let fd = (p_at(rho + h) - p_at(rho - h)) / (2.0 * h);
            let c2 = eos.sound_speed_sq(rho, temp);
            assert!((fd - c2).abs() <= 1e-6 * c2, "{eos:?} fd={fd} c2={c2}");
            let (g, p_inf, cv) = eos.stiffened_form().unwrap();
            assert!((c2 - g * (g - 1.0) * cv * temp).abs() <= 1e-10 * c2);
            assert!((c2 - g * (p0 + p_inf) / rho).abs() <= 1e-10 * c2);
        }
    }

    #[test]
    fn energy_temperature_round_trip_and_expansivity() {
        for eos in fluids() {
            for (rho, temp) in [(1.0, 300.0), (998.0, 280.0)] {
                let e = eos.internal_energy(rho, temp);
                assert!((eos.temperature(rho, e) - temp).abs() <= 1e-10 * temp);
                // α = −(1/ρ) ∂ρ/∂T at constant p.
                let p = eos.pressure(rho, temp);
                let h = 1e-4 * temp;
                let fd = -(eos.density(p, temp + h) - eos.density(p, temp - h)) / (2.0 * h) / rho;
                let a = eos.thermal_expansivity(rho, temp);
                assert!((fd - a).abs() <= 1e-6 * a, "{fd} {a}");
            }
        }
    }
}
