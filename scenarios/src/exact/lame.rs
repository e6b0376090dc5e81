//! Lamé's thick-walled cylinder in plane strain under an inner gauge pressure P (outer gauge
//! pressure 0), the exact solution of the paper's validation (validation.md §1.3):
//! A = P r_i²/(r_o² − r_i²), σ_r = A(1 − r_o²/r²), σ_θ = A(1 + r_o²/r²), σ_r + σ_θ = 2A,
//! mean stress (σ_r + σ_θ + σ_z)/3 with σ_z = ν(σ_r + σ_θ), radial displacement
//! u = ((1 + ν)/E)[(1 − 2ν) A r + A r_o²/r]. Stresses tension-positive, relative to the
//! reference pressure.

use glam::DMat3;
use mpmice_engine::components::Particles;

/// The solution for one geometry, load and material.
#[derive(Clone, Copy, Debug)]
pub struct Lame {
    /// Inner radius r_i (m).
    pub r_i: f64,
    /// Outer radius r_o (m).
    pub r_o: f64,
    /// Inner gauge pressure P (Pa).
    pub press: f64,
    /// Young's modulus E (Pa).
    pub youngs: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
}

/// Error norms of a particle stress field against [`Lame`] (validation.md §1.5), each a mean
/// over the particles.
#[derive(Clone, Copy, Debug)]
pub struct LameErrors {
    /// E_Σ = ⟨|σ_r + σ_θ − 2A|⟩/(2P).
    pub stress_error: f64,
    /// E_rθ = ⟨|σ_r − σ_r^ex| + |σ_θ − σ_θ^ex|⟩/(2P).
    pub stress_error_rtheta: f64,
    /// E_p = ⟨|p_p − p_ex|⟩/P with p = −tr σ/3 and p_ex = −2(1 + ν)A/3.
    pub pressure_error: f64,
    /// Mean radial displacement of the particles within a quarter spacing of r_i (m).
    pub displacement_inner: f64,
    /// The same at r_o (m).
    pub displacement_outer: f64,
}

impl Lame {
    /// A = P r_i²/(r_o² − r_i²).
    pub fn a(&self) -> f64 {
        self.press * self.r_i * self.r_i / (self.r_o * self.r_o - self.r_i * self.r_i)
    }

    /// σ_r(r) (Pa).
    pub fn sigma_r(&self, r: f64) -> f64 {
        self.a() * (1.0 - (self.r_o / r).powi(2))
    }

    /// σ_θ(r) (Pa).
    pub fn sigma_theta(&self, r: f64) -> f64 {
        self.a() * (1.0 + (self.r_o / r).powi(2))
    }

    /// Radial displacement u(r) (m).
    pub fn displacement(&self, r: f64) -> f64 {
        let (a, nu) = (self.a(), self.poisson);
        (1.0 + nu) / self.youngs * ((1.0 - 2.0 * nu) * a * r + a * self.r_o * self.r_o / r)
    }

    /// The mean pressure −tr σ/3 of the exact field (constant): −2(1 + ν)A/3.
    pub fn mean_pressure(&self) -> f64 {
        -2.0 * (1.0 + self.poisson) * self.a() / 3.0
    }

    /// The norms of §1.5 over the particles (radius and direction from the current position,
    /// centre at the origin), and the radial displacement at both surfaces.
    pub fn errors(&self, p: &Particles) -> LameErrors {
        let (two_a, scale) = (2.0 * self.a(), 2.0 * self.press);
        let (mut e_sum, mut e_rt, mut e_p) = (0.0, 0.0, 0.0);
        let (mut u_in, mut n_in, mut u_out, mut n_out) = (0.0, 0usize, 0.0, 0usize);
        // the outermost particle layers: within 1/4 of the typical spacing of each surface
        let spacing = p.vol0.first().map_or(0.0, |v| v.sqrt());
        for i in 0..p.len() {
            let (x, s) = (p.x[i], &p.stress[i]);
            let r = x.truncate().length();
            let (sr, st) = polar(s, x.x / r, x.y / r);
            e_sum += (sr + st - two_a).abs() / scale;
            e_rt += ((sr - self.sigma_r(r)).abs() + (st - self.sigma_theta(r)).abs()) / scale;
            let mean = -(s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0;
            e_p += (mean - self.mean_pressure()).abs() / self.press;
            let r0 = p.x0[i].truncate().length();
            let u = r - r0;
            if (r0 - self.r_i).abs() < 0.75 * spacing {
                u_in += u;
                n_in += 1;
            }
            if (r0 - self.r_o).abs() < 0.75 * spacing {
                u_out += u;
                n_out += 1;
            }
        }
        let n = p.len().max(1) as f64;
        LameErrors {
            stress_error: e_sum / n,
            stress_error_rtheta: e_rt / n,
            pressure_error: e_p / n,
            displacement_inner: u_in / n_in.max(1) as f64,
            displacement_outer: u_out / n_out.max(1) as f64,
        }
    }
}

/// (σ_r, σ_θ) of a Cartesian stress for the radial direction n = (c, s):
/// σ_r = n·σ·n, σ_θ = t·σ·t with t = (−s, c).
pub fn polar(sig: &DMat3, c: f64, s: f64) -> (f64, f64) {
    let (xx, yy, xy) = (sig.x_axis.x, sig.y_axis.y, sig.y_axis.x);
    let sr = c * c * xx + 2.0 * c * s * xy + s * s * yy;
    let st = s * s * xx - 2.0 * c * s * xy + c * c * yy;
    (sr, st)
}
