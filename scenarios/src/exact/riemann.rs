//! Exact solution of the Riemann problem of the 1D Euler equations for ideal gases (Toro,
//! "Riemann Solvers and Numerical Methods for Fluid Dynamics", ch. 4), with a possibly
//! different ratio of specific heats on each side of the contact (two-γ shock tubes such as
//! air | helium). The star pressure p* is the root of the pressure function
//!
//! ```text
//!   f(p) = f_L(p; W_L, γ_L) + f_R(p; W_R, γ_R) + (u_R − u_L) = 0,
//! ```
//!
//! with f_K the shock (Rankine–Hugoniot) branch for p > p_K and the rarefaction (isentrope)
//! branch for p ≤ p_K; u* = ½(u_L + u_R) + ½(f_R(p*) − f_L(p*)). The root is found by Newton's
//! method safeguarded by a bracket, and the solution is sampled on ξ = (x − x0)/t.
//! Units are whatever the states use (SI in the scenes).

/// A uniform ideal-gas state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GasState {
    /// Density ρ.
    pub rho: f64,
    /// Velocity u.
    pub u: f64,
    /// Pressure p.
    pub p: f64,
    /// Ratio of specific heats γ > 1.
    pub gamma: f64,
}

impl GasState {
    /// Sound speed c = √(γp/ρ).
    pub fn sound_speed(&self) -> f64 {
        (self.gamma * self.p / self.rho).sqrt()
    }
}

/// The wave on one side of the contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wave {
    /// A shock moving at `speed`.
    Shock {
        /// Shock speed.
        speed: f64,
    },
    /// A rarefaction fan between `head` and `tail` speeds.
    Rarefaction {
        /// Speed of the head (the edge facing the undisturbed state).
        head: f64,
        /// Speed of the tail (the edge facing the star region).
        tail: f64,
    },
}

/// The exact solution: initial states, star state and the two nonlinear waves.
#[derive(Clone, Copy, Debug)]
pub struct RiemannSolution {
    left: GasState,
    right: GasState,
    p_star: f64,
    u_star: f64,
    rho_star_left: f64,
    rho_star_right: f64,
    left_wave: Wave,
    right_wave: Wave,
    iterations: u32,
}

/// Relative tolerance on the change of p* between iterations.
const TOLERANCE: f64 = 1e-15;
/// Iteration limit of the p* search.
const MAX_ITERATIONS: u32 = 200;

/// f_K(p) and f_K'(p) for the gas state K.
fn pressure_function(p: f64, s: &GasState) -> (f64, f64) {
    let g = s.gamma;
    let c = s.sound_speed();
    if p > s.p {
        // Shock: (p − p_K) √(A/(p + B)), A = 2/((γ+1)ρ), B = (γ−1)/(γ+1) p_K.
        let a = 2.0 / ((g + 1.0) * s.rho);
        let b = (g - 1.0) / (g + 1.0) * s.p;
        let q = (a / (p + b)).sqrt();
        ((p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (b + p)))
    } else {
        // Rarefaction: 2c/(γ−1) [(p/p_K)^((γ−1)/2γ) − 1].
        let ratio = p / s.p;
        let e = (g - 1.0) / (2.0 * g);
        (
            2.0 * c / (g - 1.0) * (ratio.powf(e) - 1.0),
            ratio.powf(-(g + 1.0) / (2.0 * g)) / (s.rho * c),
        )
    }
}

/// Density behind the wave on side K at star pressure p.
fn star_density(p: f64, s: &GasState) -> f64 {
    let g = s.gamma;
    let ratio = p / s.p;
    if p > s.p {
        let m = (g - 1.0) / (g + 1.0);
        s.rho * (ratio + m) / (m * ratio + 1.0)
    } else {
        s.rho * ratio.powf(1.0 / g)
    }
}

/// Solve the Riemann problem (left | right). Panics if the data generate a vacuum or are not
/// positive; use [`try_solve`] to get an error instead.
pub fn solve(left: GasState, right: GasState) -> RiemannSolution {
    try_solve(left, right).unwrap_or_else(|e| panic!("{e}"))
}

/// Solve the Riemann problem, or say why it has no vacuum-free solution.
pub fn try_solve(left: GasState, right: GasState) -> Result<RiemannSolution, String> {
    for (side, s) in [("left", &left), ("right", &right)] {
        if !(s.rho > 0.0 && s.p > 0.0 && s.gamma > 1.0 && s.u.is_finite()) {
            return Err(format!("{side} state must have ρ > 0, p > 0, γ > 1: {s:?}"));
        }
    }
    let (cl, cr) = (left.sound_speed(), right.sound_speed());
    let du = right.u - left.u;
    if 2.0 * cl / (left.gamma - 1.0) + 2.0 * cr / (right.gamma - 1.0) <= du {
        return Err(format!("the states generate a vacuum (Δu = {du})"));
    }
    let f = |p: f64| {
        let (fl, dl) = pressure_function(p, &left);
        let (fr, dr) = pressure_function(p, &right);
        (fl + fr + du, dl + dr)
    };
    // f is increasing in p; f(0+) < 0 without vacuum. Bracket the root.
    let (mut lo, mut hi) = (0.0, left.p.max(right.p));
    while f(hi).0 < 0.0 {
        lo = hi;
        hi *= 2.0;
    }
    // Primitive-variable (linearised) guess, kept inside the bracket.
    let rho_bar = 0.5 * (left.rho + right.rho);
    let c_bar = 0.5 * (cl + cr);
    let pvrs = 0.5 * (left.p + right.p) - 0.125 * du * rho_bar * c_bar;
    let mut p = if pvrs > lo && pvrs < hi {
        pvrs
    } else {
        0.5 * (lo + hi)
    };
    let mut iterations = 0;
    loop {
        iterations += 1;
        let (fp, dfp) = f(p);
        if fp == 0.0 {
            break;
        }
        if fp < 0.0 {
            lo = p;
        } else {
            hi = p;
        }
        let newton = p - fp / dfp;
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let change = 2.0 * (next - p).abs() / (next + p);
        p = next;
        if change < TOLERANCE || hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
        if iterations >= MAX_ITERATIONS {
            return Err(format!("p* did not converge: bracket [{lo}, {hi}]"));
        }
    }
    let (fl, _) = pressure_function(p, &left);
    let (fr, _) = pressure_function(p, &right);
    let u_star = 0.5 * (left.u + right.u) + 0.5 * (fr - fl);
    let wave = |s: &GasState, sign: f64| -> Wave {
        let (g, c) = (s.gamma, s.sound_speed());
        if p > s.p {
            let m = ((g + 1.0) / (2.0 * g) * p / s.p + (g - 1.0) / (2.0 * g)).sqrt();
            Wave::Shock {
                speed: s.u + sign * c * m,
            }
        } else {
            let c_star = c * (p / s.p).powf((g - 1.0) / (2.0 * g));
            Wave::Rarefaction {
                head: s.u + sign * c,
                tail: u_star + sign * c_star,
            }
        }
    };
    Ok(RiemannSolution {
        left,
        right,
        p_star: p,
        u_star,
        rho_star_left: star_density(p, &left),
        rho_star_right: star_density(p, &right),
        left_wave: wave(&left, -1.0),
        right_wave: wave(&right, 1.0),
        iterations,
    })
}

impl RiemannSolution {
    /// Star-region pressure p*.
    pub fn p_star(&self) -> f64 {
        self.p_star
    }

    /// Star-region (contact) velocity u*.
    pub fn u_star(&self) -> f64 {
        self.u_star
    }

    /// The initial left and right states.
    pub fn states(&self) -> (GasState, GasState) {
        (self.left, self.right)
    }

    /// Densities left and right of the contact in the star region.
    pub fn rho_star(&self) -> (f64, f64) {
        (self.rho_star_left, self.rho_star_right)
    }

    /// The left- and right-facing waves.
    pub fn waves(&self) -> (Wave, Wave) {
        (self.left_wave, self.right_wave)
    }

    /// Iterations the p* search took.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// Is ξ on the left (initially left) side of the contact?
    pub fn is_left_of_contact(&self, xi: f64) -> bool {
        xi <= self.u_star
    }

    /// (ρ, u, p) at similarity coordinate ξ = (x − x0)/t.
    pub fn sample(&self, xi: f64) -> (f64, f64, f64) {
        let (p_s, u_s) = (self.p_star, self.u_star);
        if self.is_left_of_contact(xi) {
            let s = &self.left;
            let (g, c) = (s.gamma, s.sound_speed());
            match self.left_wave {
                Wave::Shock { speed } => {
                    if xi <= speed {
                        (s.rho, s.u, s.p)
                    } else {
                        (self.rho_star_left, u_s, p_s)
                    }
                }
                Wave::Rarefaction { head, tail } => {
                    if xi <= head {
                        (s.rho, s.u, s.p)
                    } else if xi >= tail {
                        (self.rho_star_left, u_s, p_s)
                    } else {
                        let k = 2.0 / (g + 1.0) + (g - 1.0) / ((g + 1.0) * c) * (s.u - xi);
                        (
                            s.rho * k.powf(2.0 / (g - 1.0)),
                            2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * s.u + xi),
                            s.p * k.powf(2.0 * g / (g - 1.0)),
                        )
                    }
                }
            }
        } else {
            let s = &self.right;
            let (g, c) = (s.gamma, s.sound_speed());
            match self.right_wave {
                Wave::Shock { speed } => {
                    if xi >= speed {
                        (s.rho, s.u, s.p)
                    } else {
                        (self.rho_star_right, u_s, p_s)
                    }
                }
                Wave::Rarefaction { head, tail } => {
                    if xi >= head {
                        (s.rho, s.u, s.p)
                    } else if xi <= tail {
                        (self.rho_star_right, u_s, p_s)
                    } else {
                        let k = 2.0 / (g + 1.0) - (g - 1.0) / ((g + 1.0) * c) * (s.u - xi);
                        (
                            s.rho * k.powf(2.0 / (g - 1.0)),
                            2.0 / (g + 1.0) * (-c + 0.5 * (g - 1.0) * s.u + xi),
                            s.p * k.powf(2.0 * g / (g - 1.0)),
                        )
                    }
                }
            }
        }
    }

    /// γ of the gas at ξ (left gas left of the contact).
    pub fn gamma_at(&self, xi: f64) -> f64 {
        if self.is_left_of_contact(xi) {
            self.left.gamma
        } else {
            self.right.gamma
        }
    }

    /// Cell average of (ρ, u, p) over ξ ∈ [a, b] by Gauss–Legendre quadrature on `n`
    /// sub-intervals (the exact solution is piecewise smooth; discontinuities inside a cell
    /// are resolved to O(1/n)).
    pub fn average(&self, a: f64, b: f64, n: usize) -> (f64, f64, f64) {
        const X: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
        const W: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        let h = (b - a) / n as f64;
        let mut acc = (0.0, 0.0, 0.0);
        for i in 0..n {
            let mid = a + (i as f64 + 0.5) * h;
            for (x, w) in X.iter().zip(W) {
                let (r, u, p) = self.sample(mid + 0.5 * h * x);
                acc.0 += w * r;
                acc.1 += w * u;
                acc.2 += w * p;
            }
        }
        let s = 0.5 / n as f64;
        (acc.0 * s, acc.1 * s, acc.2 * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gas(rho: f64, u: f64, p: f64, gamma: f64) -> GasState {
        GasState { rho, u, p, gamma }
    }

    #[test]
    fn sod_star_state_matches_the_published_values() {
        // Toro, Table 4.2, test 1: p* = 0.30313, u* = 0.92745 (5 significant digits).
        let s = solve(gas(1.0, 0.0, 1.0, 1.4), gas(0.125, 0.0, 0.1, 1.4));
        assert!((s.p_star() - 0.30313).abs() < 5e-6, "{}", s.p_star());
        assert!((s.u_star() - 0.92745).abs() < 5e-6, "{}", s.u_star());
        // Toro's ρ*_L = 0.42632, ρ*_R = 0.26557 for the same test.
        let (rl, rr) = s.rho_star();
        assert!(
            (rl - 0.42632).abs() < 5e-6 && (rr - 0.26557).abs() < 5e-6,
            "{rl} {rr}"
        );
        assert!(matches!(
            s.waves(),
            (Wave::Rarefaction { .. }, Wave::Shock { .. })
        ));
    }

    #[test]
    fn toro_tests_two_to_five() {
        // Toro, Table 4.3 (γ = 1.4): (p*, u*) of tests 2–5.
        let cases = [
            (
                gas(1.0, -2.0, 0.4, 1.4),
                gas(1.0, 2.0, 0.4, 1.4),
                0.00189,
                0.0,
                5e-6,
            ),
            (
                gas(1.0, 0.0, 1000.0, 1.4),
                gas(1.0, 0.0, 0.01, 1.4),
                460.894,
                19.5975,
                5e-4,
            ),
            (
                gas(1.0, 0.0, 0.01, 1.4),
                gas(1.0, 0.0, 100.0, 1.4),
                46.0950,
                -6.19633,
                5e-5,
            ),
            (
                // Test 5's data are 6-digit roundings of the star states of tests 3 and 4,
                // which moves p* by ~4e-6 relative.
                gas(5.99924, 19.5975, 460.894, 1.4),
                gas(5.99242, -6.19633, 46.0950, 1.4),
                1691.64,
                8.68975,
                1e-2,
            ),
        ];
        for (l, r, p, u, tol) in cases {
            let s = solve(l, r);
            assert!((s.p_star() - p).abs() < tol, "p* {} vs {p}", s.p_star());
            assert!(
                (s.u_star() - u).abs() < tol.max(5e-5),
                "u* {} vs {u}",
                s.u_star()
            );
        }
    }

    #[test]
    fn mirror_symmetry() {
        let (l, r) = (gas(1.0, 0.3, 1.0, 1.4), gas(0.2, -0.1, 0.05, 5.0 / 3.0));
        let a = solve(l, r);
        let mirror = |s: GasState| GasState { u: -s.u, ..s };
        let b = solve(mirror(r), mirror(l));
        assert!((a.p_star() - b.p_star()).abs() <= 1e-14 * a.p_star());
        assert!((a.u_star() + b.u_star()).abs() <= 1e-13);
        for i in 0..200 {
            let xi = -3.0 + 6.0 * (i as f64 + 0.37) / 200.0;
            let (ra, ua, pa) = a.sample(xi);
            let (rb, ub, pb) = b.sample(-xi);
            assert!(
                (ra - rb).abs() <= 1e-12 * ra
                    && (ua + ub).abs() <= 1e-12
                    && (pa - pb).abs() <= 1e-12 * pa,
                "ξ = {xi}"
            );
        }
    }

    /// Rankine–Hugoniot across a shock of speed S between states (ρ, u, p) 1 and 2 of gas γ.
    fn assert_rankine_hugoniot(a: (f64, f64, f64), b: (f64, f64, f64), speed: f64, g: f64) {
        let flux = |(r, u, p): (f64, f64, f64)| {
            let w = u - speed;
            let e = p / ((g - 1.0) * r) + 0.5 * w * w;
            [r * w, r * w * w + p, r * w * (e + p / r)]
        };
        let (fa, fb) = (flux(a), flux(b));
        for k in 0..3 {
            let scale = fa[k].abs().max(fb[k].abs()).max(1e-300);
            assert!(
                (fa[k] - fb[k]).abs() <= 1e-11 * scale,
                "RH component {k}: {} vs {}",
                fa[k],
                fb[k]
            );
        }
    }

    #[test]
    fn two_gamma_contact_is_consistent() {
        // Air | helium, the SI tube of the shock-tube scenes (pressure ratio 10).
        let l = gas(1.17683, 0.0, 101325.0, 1.4);
        let r = gas(0.117683, 0.0, 10132.5, 5.0 / 3.0);
        let s = solve(l, r);
        let (ps, us) = (s.p_star(), s.u_star());
        assert!(ps > r.p && ps < l.p && us > 0.0);
        // p and u continuous across the contact, ρ jumps.
        let eps = 1e-9 * us;
        let (rl, ul, pl) = s.sample(us - eps);
        let (rr, ur, pr) = s.sample(us + eps);
        assert!((pl - ps).abs() <= 1e-12 * ps && (pr - ps).abs() <= 1e-12 * ps);
        assert!((ul - us).abs() <= 1e-12 * us && (ur - us).abs() <= 1e-12 * us);
        assert!((rl - rr).abs() > 1e-3 * rl);
        assert_eq!(s.gamma_at(us - eps), 1.4);
        assert_eq!(s.gamma_at(us + eps), 5.0 / 3.0);
        // Right shock: Rankine–Hugoniot with γ_R.
        let Wave::Shock { speed } = s.waves().1 else {
            panic!("expected a right shock")
        };
        assert_rankine_hugoniot((r.rho, r.u, r.p), (rr, ur, pr), speed, r.gamma);
        // Left rarefaction: isentropic with u + 2c/(γ−1) constant, and continuous at its edges.
        let Wave::Rarefaction { head, tail } = s.waves().0 else {
            panic!("expected a left fan")
        };
        let jl = l.u + 2.0 * l.sound_speed() / (l.gamma - 1.0);
        let entropy = l.p / l.rho.powf(l.gamma);
        for i in 0..=10 {
            let xi = head + (tail - head) * i as f64 / 10.0;
            let (rho, u, p) = s.sample(xi);
            let c = (l.gamma * p / rho).sqrt();
            assert!((u + 2.0 * c / (l.gamma - 1.0) - jl).abs() <= 1e-10 * jl);
            assert!((p / rho.powf(l.gamma) - entropy).abs() <= 1e-10 * entropy);
            // Characteristic ξ = u − c inside the fan.
            assert!(
                (u - c - xi).abs() <= 1e-9 * c,
                "ξ = {xi}: u − c = {}",
                u - c
            );
        }
        // Changing γ_R changes the answer (the solver really uses two γ).
        let same = solve(l, GasState { gamma: 1.4, ..r });
        assert!((same.p_star() - ps).abs() > 1e-3 * ps);
    }

    #[test]
    fn two_shocks_satisfy_rankine_hugoniot_on_both_sides() {
        let l = gas(2.0, 1.5, 3.0, 1.3);
        let r = gas(0.5, -1.0, 1.0, 1.9);
        let s = solve(l, r);
        let (Wave::Shock { speed: sl }, Wave::Shock { speed: sr }) = s.waves() else {
            panic!("{:?}", s.waves())
        };
        let (rl, rr) = s.rho_star();
        assert_rankine_hugoniot((l.rho, l.u, l.p), (rl, s.u_star(), s.p_star()), sl, l.gamma);
        assert_rankine_hugoniot((r.rho, r.u, r.p), (rr, s.u_star(), s.p_star()), sr, r.gamma);
        assert!(s.iterations() < 20);
    }

    #[test]
    fn vacuum_is_an_error_and_averages_are_consistent() {
        assert!(
            try_solve(gas(1.0, -20.0, 0.4, 1.4), gas(1.0, 20.0, 0.4, 1.4))
                .unwrap_err()
                .contains("vacuum")
        );
        let s = solve(gas(1.0, 0.0, 1.0, 1.4), gas(0.125, 0.0, 0.1, 1.4));
        // Average over a uniform region equals the value.
        let (r, u, p) = s.average(-3.0, -2.0, 4);
        assert!((r - 1.0).abs() < 1e-14 && u.abs() < 1e-14 && (p - 1.0).abs() < 1e-14);
        // Average across the shock: the jump is split in proportion.
        let Wave::Shock { speed } = s.waves().1 else {
            panic!()
        };
        let (r, _, _) = s.average(speed - 0.1, speed + 0.1, 1000);
        let expect = 0.5 * (s.rho_star().1 + 0.125);
        assert!((r - expect).abs() < 1e-3, "{r} {expect}");
    }
}
