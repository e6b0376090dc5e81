//! Exact solution of the Riemann problem of the 1D Euler equations for a stiffened gas,
//! p = (γ − 1) ρ e − γ p∞, the same γ and p∞ on both sides (a water tube). Written from the
//! equations, not from the engine's EOS code.
//!
//! With p̃ = p + p∞ the equations are those of an ideal gas of the same γ:
//! ρe = (p̃ − p∞)/(γ − 1) + p∞ = p̃/(γ − 1) + p∞, so the total energy E = Ẽ + p∞ differs
//! from the ideal-gas Ẽ = p̃/(γ − 1) + ½ρu² by a constant, the momentum flux
//! ρu² + p = ρu² + p̃ − p∞ by a constant, and the energy flux u(E + p) = u(Ẽ + p̃) not at
//! all. The conservation laws (constants drop out of ∂_t and ∂_x) and the Rankine–Hugoniot
//! conditions (jumps of the same fluxes) are therefore those of the ideal gas in (ρ, u, p̃),
//! and so are the isentropes (p̃ ρ^−γ constant) and the sound speed c² = γ p̃/ρ =
//! γ (p + p∞)/ρ. The exact solution is the ideal-gas one of the shifted states
//! ([`crate::exact::riemann`]), with p = p̃ − p∞.

use super::riemann::{GasState, RiemannSolution, Wave, try_solve};

/// A uniform stiffened-gas state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffenedState {
    /// Density ρ.
    pub rho: f64,
    /// Velocity u.
    pub u: f64,
    /// Pressure p.
    pub p: f64,
    /// γ > 1.
    pub gamma: f64,
    /// Stiffening pressure p∞ ≥ 0 (0: an ideal gas).
    pub p_inf: f64,
}

impl StiffenedState {
    /// Sound speed c = √(γ (p + p∞)/ρ).
    pub fn sound_speed(&self) -> f64 {
        (self.gamma * (self.p + self.p_inf) / self.rho).sqrt()
    }

    fn shifted(&self) -> GasState {
        GasState {
            rho: self.rho,
            u: self.u,
            p: self.p + self.p_inf,
            gamma: self.gamma,
        }
    }
}

/// The exact stiffened-gas solution.
#[derive(Clone, Copy, Debug)]
pub struct StiffenedSolution {
    shifted: RiemannSolution,
    p_inf: f64,
}

/// Solve the stiffened-gas Riemann problem (p∞ must be the same on both sides).
pub fn try_solve_stiffened(
    left: StiffenedState,
    right: StiffenedState,
) -> Result<StiffenedSolution, String> {
    if left.p_inf != right.p_inf {
        return Err(format!(
            "the stiffened-gas Riemann solution needs one p∞ on both sides, got {} and {}",
            left.p_inf, right.p_inf
        ));
    }
    Ok(StiffenedSolution {
        shifted: try_solve(left.shifted(), right.shifted())?,
        p_inf: left.p_inf,
    })
}

impl StiffenedSolution {
    /// Star pressure p*.
    pub fn p_star(&self) -> f64 {
        self.shifted.p_star() - self.p_inf
    }

    /// Contact velocity u*.
    pub fn u_star(&self) -> f64 {
        self.shifted.u_star()
    }

    /// The two waves (speeds are those of the shifted problem, the same).
    pub fn waves(&self) -> (Wave, Wave) {
        self.shifted.waves()
    }

    /// (ρ, u, p) at ξ = (x − x0)/t.
    pub fn sample(&self, xi: f64) -> (f64, f64, f64) {
        let (rho, u, p) = self.shifted.sample(xi);
        (rho, u, p - self.p_inf)
    }

    /// The p∞ of both sides.
    pub fn p_inf(&self) -> f64 {
        self.p_inf
    }

    /// The ideal-gas solution in p̃ = p + p∞.
    pub fn shifted(&self) -> &RiemannSolution {
        &self.shifted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The water tube 1e9 | 1e5 Pa at ρ = 1000, γ = 4.4, p∞ = 6e8: the star state satisfies
    /// the stiffened-gas jump conditions written directly (not through the shift) across the
    /// right shock, and the left rarefaction's isentrope (p + p∞) ρ^−γ.
    #[test]
    fn water_tube_star_state_satisfies_the_stiffened_jump_conditions() {
        let (g, pi) = (4.4, 6e8);
        let l = StiffenedState {
            rho: 1000.0,
            u: 0.0,
            p: 1e9,
            gamma: g,
            p_inf: pi,
        };
        let r = StiffenedState {
            rho: 1000.0,
            u: 0.0,
            p: 1e5,
            gamma: g,
            p_inf: pi,
        };
        let s = try_solve_stiffened(l, r).unwrap();
        let (ps, us) = (s.p_star(), s.u_star());
        let Wave::Shock { speed } = s.waves().1 else {
            panic!("right wave is a shock")
        };
        let rho_r = s.sample(0.5 * (us + speed)).0;
        // mass and momentum across the shock in its frame
        let (m0, m1) = (r.rho * (r.u - speed), rho_r * (us - speed));
        assert!((m0 - m1).abs() <= 1e-9 * m0.abs(), "{m0} {m1}");
        let (f0, f1) = (m0 * (r.u - speed) + r.p, m1 * (us - speed) + ps);
        assert!((f0 - f1).abs() <= 1e-9 * f0.abs(), "{f0} {f1}");
        // energy: e = (p + γ p∞)/((γ − 1) ρ); total enthalpy e + p/ρ + ½w² conserved
        let e = |p: f64, rho: f64| (p + g * pi) / ((g - 1.0) * rho);
        let h0 = e(r.p, r.rho) + r.p / r.rho + 0.5 * (r.u - speed).powi(2);
        let h1 = e(ps, rho_r) + ps / rho_r + 0.5 * (us - speed).powi(2);
        assert!((h0 - h1).abs() <= 1e-9 * h0, "{h0} {h1}");
        // the undisturbed water's sound speed bounds the shock from below
        assert!(
            speed > r.sound_speed(),
            "{speed} vs c = {}",
            r.sound_speed()
        );
        let rho_l = s.sample(0.5 * us).0;
        let k = |p: f64, rho: f64| (p + pi) / rho.powf(g);
        assert!((k(ps, rho_l) - k(l.p, l.rho)).abs() <= 1e-9 * k(l.p, l.rho));
        assert!(ps > r.p && ps < l.p && us > 0.0);
    }
}
