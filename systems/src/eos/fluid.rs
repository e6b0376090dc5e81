//! Equations of state of the ICE fluids (paper §2.2, "closed by an equation of state"):
//! * ideal gas: p = (γ − 1) ρ c_v T, e = c_v T;
//! * stiffened gas: p = (γ − 1) ρ c_v T − p∞, e = c_v T + p∞/ρ, so that
//!   p = (γ − 1) ρ e − γ p∞ (the usual stiffened-gas form).
//!
//! Both give c² = γ(γ − 1) c_v T = γ (p + p∞)/ρ and α = 1/T. Pressures are absolute (Pa),
//! densities are micro-densities (kg/m³), temperatures in K, e in J/kg.

use mpmice_engine::scene::EosSpec;

/// Equation of state of a fluid material (a component on the material entity).
#[derive(bevy_ecs::component::Component, Clone, Copy, Debug, PartialEq)]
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
}

impl FluidEos {
    /// The EOS of a scene material (`cv` is the material's `specific_heat`).
    pub fn from_spec(spec: &EosSpec, cv: f64) -> Self {
        match *spec {
            EosSpec::IdealGas { gamma } => FluidEos::IdealGas { gamma, cv },
            EosSpec::StiffenedGas { gamma, p_inf } => FluidEos::StiffenedGas { gamma, p_inf, cv },
        }
    }

    /// (γ, p∞, c_v); p∞ = 0 for an ideal gas.
    #[inline]
    fn params(&self) -> (f64, f64, f64) {
        match *self {
            FluidEos::IdealGas { gamma, cv } => (gamma, 0.0, cv),
            FluidEos::StiffenedGas { gamma, p_inf, cv } => (gamma, p_inf, cv),
        }
    }

    /// Ratio of specific heats γ.
    pub fn gamma(&self) -> f64 {
        self.params().0
    }

    /// Stiffening pressure p∞ (0 for an ideal gas).
    pub fn p_inf(&self) -> f64 {
        self.params().1
    }

    /// Pressure p(ρ, T) = (γ − 1) ρ c_v T − p∞ (Pa).
    #[inline]
    pub fn pressure(&self, rho: f64, temp: f64) -> f64 {
        let (g, p_inf, cv) = self.params();
        (g - 1.0) * rho * cv * temp - p_inf
    }

    /// ∂p/∂ρ at constant T = (γ − 1) c_v T (the Newton derivative of the equilibration).
    #[inline]
    pub fn dp_drho(&self, _rho: f64, temp: f64) -> f64 {
        let (g, _, cv) = self.params();
        (g - 1.0) * cv * temp
    }

    /// ρ(p, T) = (p + p∞)/((γ − 1) c_v T), inverse of [`FluidEos::pressure`].
    #[inline]
    pub fn density(&self, p: f64, temp: f64) -> f64 {
        let (g, p_inf, cv) = self.params();
        (p + p_inf) / ((g - 1.0) * cv * temp)
    }

    /// Adiabatic sound speed squared c² = ∂p/∂ρ|_e + (p/ρ²) ∂p/∂e|_ρ. With
    /// p = (γ − 1)ρe − γp∞: c² = (γ − 1)(e + p/ρ) = γ(γ − 1) c_v T.
    #[inline]
    pub fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        let g = self.params().0;
        let e = self.internal_energy(rho, temp);
        let p = self.pressure(rho, temp);
        let dp_drho_e = (g - 1.0) * e;
        let dp_de = (g - 1.0) * rho;
        dp_drho_e + p / (rho * rho) * dp_de
    }

    /// Constant-pressure thermal expansivity α = −(1/ρ) ∂ρ/∂T|_p = 1/T (step 11).
    #[inline]
    pub fn thermal_expansivity(&self, _rho: f64, temp: f64) -> f64 {
        1.0 / temp
    }

    /// Specific internal energy e(ρ, T) = c_v T + p∞/ρ (J/kg).
    #[inline]
    pub fn internal_energy(&self, rho: f64, temp: f64) -> f64 {
        let (_, p_inf, cv) = self.params();
        cv * temp + p_inf / rho
    }

    /// Temperature T(ρ, e) = (e − p∞/ρ)/c_v, inverse of [`FluidEos::internal_energy`].
    #[inline]
    pub fn temperature(&self, rho: f64, e: f64) -> f64 {
        let (_, p_inf, cv) = self.params();
        (e - p_inf / rho) / cv
    }

    /// Specific heat at constant volume c_v (J/(kg·K)).
    #[inline]
    pub fn cv(&self) -> f64 {
        self.params().2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                        (p2 - p).abs() <= 1e-12 * (p + eos.p_inf()),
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
            let (rho, temp) = (if eos.p_inf() > 0.0 { 1000.0 } else { 1.2 }, 300.0);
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
            let (g, p_inf, cv) = eos.params();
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
