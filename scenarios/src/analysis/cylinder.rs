//! The pressurised thick cylinder against Lamé's solution (validation.md §1.5): the particle
//! stresses of the solid, resolved into radial and hoop components, against the exact
//! plane-strain profile for the pressure measured on the bore; radial displacements of the
//! bore and the outer surface; the quasi-static check of §1.4; the σ(r) profile of the
//! particle row nearest the x-axis (the paper's Fig. 2a) as CSV and SVG.
//!
//! # Use from another scene (the coupled `cylinder`)
//!
//! The functions below take plain particle data, so any scene can call them:
//!
//! * [`stress_metrics`]`(spec, P, x, σ)` → [`StressMetrics`]: with n = (x − c)/r and
//!   t = ẑ × n, σ_r = n·σ·n, σ_θ = t·σ·t at every particle, and A = P r_i²/(r_o² − r_i²):
//!   E_Σ = mean |σ_r + σ_θ − 2A|/(2P) (`stress_error`), E_rθ = mean (|σ_r − σ_r^ex(r)| +
//!   |σ_θ − σ_θ^ex(r)|)/(2P) (`stress_error_rtheta`), E_p = mean |p − p_ex|/P with
//!   p = −tr σ/3 (`pressure_error`), plus the L2 and L∞ versions of E_Σ. P is the gauge
//!   pressure acting on the bore: the applied load here, the measured inner-gas pressure
//!   (minus p_ref) in the coupled scene; σ must be the gauge stress.
//! * [`displacement_metrics`]`(spec, P, x0, x, h_p)` → [`DisplacementMetrics`]: mean radial
//!   displacement of the particles within h_p of r_i and of r_o against the exact u at their
//!   reference radii.
//! * [`solid_metrics`]`(spec, P, particles, h_p)`: all of the above as `summary.json`
//!   entries with the names this scene uses (`stress_error`, …, `inner_pressure`, `u_inner`).
//! * [`sigma_profile`]`(spec, P, x, σ, h_p)` → rows (r, σ_r, σ_θ, exact σ_r, exact σ_θ) of the
//!   particle row nearest the x-axis; [`profile_csv`] and [`profile_svg`] format them.
//! * [`CylinderSpec::from_scene`] reads the centre and radii from the `[analysis]` table and
//!   E, ν from the solid's model.
//!
//! The exact solution comes from [`crate::exact::lame`]; nothing here restates it.

use super::Analysis;
use crate::exact::lame::LameCylinder;
use crate::plot;
use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use mpmice_engine::components::{Material, ParticleLayout, Particles};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::SimClock;
use mpmice_engine::scene::Scene;
use mpmice_systems::law_params::parse_params;
use mpmice_systems::models::{linear_elastic, neo_hookean};
use mpmice_systems::mpm::surface_pressure::SurfacePressureLoads;
use serde::Deserialize;
use serde_json::{Map, Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// Geometry and elastic constants of the cylinder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderSpec {
    /// Axis position in the x–y plane (m; z is ignored).
    pub center: DVec3,
    /// Bore radius r_i (m).
    pub inner_radius: f64,
    /// Outer radius r_o (m).
    pub outer_radius: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
}

impl CylinderSpec {
    /// The exact solution for bore pressure `pressure` (Pa, gauge).
    pub fn exact(&self, pressure: f64) -> LameCylinder {
        LameCylinder {
            inner_radius: self.inner_radius,
            outer_radius: self.outer_radius,
            pressure,
            youngs_modulus: self.youngs_modulus,
            poisson_ratio: self.poisson_ratio,
        }
    }

    /// Centre and radii from the scene's `[analysis]` table (`center`, `inner_radius`,
    /// `outer_radius`, `material`), E and ν from that material's model.
    pub fn from_scene(scene: &Scene) -> Result<(Self, CylinderParams), SceneError> {
        let p: CylinderParams = super::params(scene)?;
        if !(p.inner_radius > 0.0 && p.outer_radius > p.inner_radius) {
            return Err(SceneError::new(
                "analysis.outer_radius",
                format!(
                    "need 0 < inner_radius < outer_radius, got {} and {}",
                    p.inner_radius, p.outer_radius
                ),
            ));
        }
        let model = scene
            .materials
            .get(p.material)
            .and_then(|m| m.model.as_ref())
            .ok_or_else(|| {
                SceneError::new(
                    "analysis.material",
                    format!("material {} is not a solid", p.material),
                )
            })?;
        let elastic = match model.law.as_str() {
            linear_elastic::NAME => {
                parse_params::<linear_elastic::LinearElasticParams>(&model.params)
                    .ok()
                    .map(|q| (q.youngs_modulus, q.poisson_ratio))
            }
            neo_hookean::NAME => parse_params::<neo_hookean::NeoHookeanParams>(&model.params)
                .ok()
                .map(|q| (q.youngs_modulus, q.poisson_ratio)),
            _ => None,
        };
        let Some((youngs_modulus, poisson_ratio)) = elastic else {
            return Err(SceneError::new(
                "analysis.material",
                "the cylinder analysis needs a linear-elastic or neo-Hookean solid (E, ν)",
            ));
        };
        Ok((
            Self {
                center: DVec3::new(p.center[0], p.center[1], 0.0),
                inner_radius: p.inner_radius,
                outer_radius: p.outer_radius,
                youngs_modulus,
                poisson_ratio,
            },
            p,
        ))
    }

    /// Radius and radial unit vector of a point (x–y plane).
    fn polar(&self, x: DVec3) -> (f64, DVec3) {
        let d = DVec3::new(x.x - self.center.x, x.y - self.center.y, 0.0);
        let r = d.length();
        (r, d / r)
    }
}

/// (σ_r, σ_θ) = (n·σ·n, t·σ·t) for the radial unit vector n, t = ẑ × n.
pub fn polar_stress(stress: &DMat3, n: DVec3) -> (f64, f64) {
    let t = DVec3::new(-n.y, n.x, 0.0);
    (n.dot(*stress * n), t.dot(*stress * t))
}

/// Parameters of the `cylinder` analysis table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderParams {
    /// Axis position (m).
    pub center: [f64; 3],
    /// Bore radius (m).
    pub inner_radius: f64,
    /// Outer radius (m).
    pub outer_radius: f64,
    /// Index of the solid material (default 0).
    #[serde(default)]
    pub material: usize,
    /// Length of the closing window of the quasi-static check (s, default 5e-4).
    #[serde(default = "default_window")]
    pub sample_window: f64,
    /// The coupled scene: index of the gas that pressurizes the bore. The bore pressure is
    /// then the gas's mass-weighted mean gauge pressure over the cells it fills to θ > 0.99
    /// (validation.md §1.4, "measured P") instead of the applied surface load.
    #[serde(default)]
    pub gas: Option<usize>,
}

fn default_window() -> f64 {
    5e-4
}

/// The stress errors of §1.5 (all normalised by the bore pressure P).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StressMetrics {
    /// E_Σ: mean |σ_r + σ_θ − 2A|/(2P).
    pub stress_error: f64,
    /// L2 version of E_Σ: √(mean ((σ_r + σ_θ − 2A)/(2P))²).
    pub stress_error_l2: f64,
    /// L∞ version of E_Σ.
    pub stress_error_max: f64,
    /// E_rθ: mean (|σ_r − σ_r^ex| + |σ_θ − σ_θ^ex|)/(2P).
    pub stress_error_rtheta: f64,
    /// E_p: mean |p − p_ex|/P, p = −tr σ/3.
    pub pressure_error: f64,
    /// Particles measured.
    pub particles: usize,
}

/// The stress errors of the particles at `x` with gauge stresses `stress` for bore pressure
/// `pressure` (see the module doc).
pub fn stress_metrics(
    spec: &CylinderSpec,
    pressure: f64,
    x: &[DVec3],
    stress: &[DMat3],
) -> StressMetrics {
    let ex = spec.exact(pressure);
    let two_a = 2.0 * ex.a();
    let p_ex = ex.mean_pressure();
    let mut m = StressMetrics {
        particles: x.len(),
        ..Default::default()
    };
    if x.is_empty() || pressure == 0.0 {
        let nan = f64::NAN;
        return StressMetrics {
            stress_error: nan,
            stress_error_l2: nan,
            stress_error_max: nan,
            stress_error_rtheta: nan,
            pressure_error: nan,
            particles: x.len(),
        };
    }
    let scale = 2.0 * pressure.abs();
    let (mut sum_sq, mut sum, mut sum_rt, mut sum_p) = (0.0, 0.0, 0.0, 0.0);
    for (xp, s) in x.iter().zip(stress) {
        let (r, n) = spec.polar(*xp);
        let (sr, st) = polar_stress(s, n);
        let e = (sr + st - two_a).abs() / scale;
        sum += e;
        sum_sq += e * e;
        m.stress_error_max = m.stress_error_max.max(e);
        sum_rt += ((sr - ex.sigma_r(r)).abs() + (st - ex.sigma_theta(r)).abs()) / scale;
        let p = -(s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0;
        sum_p += (p - p_ex).abs() / pressure.abs();
    }
    let n = x.len() as f64;
    m.stress_error = sum / n;
    m.stress_error_l2 = (sum_sq / n).sqrt();
    m.stress_error_rtheta = sum_rt / n;
    m.pressure_error = sum_p / n;
    m
}

/// Radial displacements of the bore and the outer surface.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DisplacementMetrics {
    /// Mean |x − c| − |X − c| of the particles with r_i ≤ |X − c| < r_i + h_p (m).
    pub inner: f64,
    /// Mean exact u(|X − c|) of the same particles (m).
    pub inner_exact: f64,
    /// The same for r_o − h_p < |X − c| ≤ r_o (m).
    pub outer: f64,
    /// Mean exact u of those (m).
    pub outer_exact: f64,
}

/// Radial displacements of the particles (reference `x0`, current `x`) of the surface layers
/// of depth `spacing` at r_i and r_o, against Lamé at their reference radii.
pub fn displacement_metrics(
    spec: &CylinderSpec,
    pressure: f64,
    x0: &[DVec3],
    x: &[DVec3],
    spacing: f64,
) -> DisplacementMetrics {
    let ex = spec.exact(pressure);
    let (mut si, mut sie, mut ni, mut so, mut soe, mut no) = (0.0, 0.0, 0, 0.0, 0.0, 0);
    for (a, b) in x0.iter().zip(x) {
        let (r0, _) = spec.polar(*a);
        let (r1, _) = spec.polar(*b);
        if r0 < spec.inner_radius + spacing {
            si += r1 - r0;
            sie += ex.radial_displacement(r0);
            ni += 1;
        }
        if r0 > spec.outer_radius - spacing {
            so += r1 - r0;
            soe += ex.radial_displacement(r0);
            no += 1;
        }
    }
    let mean = |s: f64, n: i32| if n > 0 { s / n as f64 } else { f64::NAN };
    DisplacementMetrics {
        inner: mean(si, ni),
        inner_exact: mean(sie, ni),
        outer: mean(so, no),
        outer_exact: mean(soe, no),
    }
}

/// The accuracy metrics of one solid as `summary.json` entries: `stress_error` (E_Σ),
/// `stress_error_l2`, `stress_error_max`, `stress_error_rtheta` (E_rθ), `pressure_error`
/// (E_p), `inner_pressure` (= `pressure`), `u_inner`, `u_inner_exact`, `u_inner_error`
/// (relative), and the same for `u_outer`. `spacing` is the particle spacing h_p (the depth of
/// the surface layers of [`displacement_metrics`]). The coupled scene calls this with its
/// measured bore pressure, so both cylinders report the same names.
pub fn solid_metrics(
    spec: &CylinderSpec,
    pressure: f64,
    p: &Particles,
    spacing: f64,
) -> Map<String, Value> {
    let m = stress_metrics(spec, pressure, &p.x, &p.stress);
    let u = displacement_metrics(spec, pressure, &p.x0, &p.x, spacing);
    let rel = |a: f64, b: f64| (a - b) / b;
    let mut out = Map::new();
    out.insert("stress_error".into(), json!(m.stress_error));
    out.insert("stress_error_l2".into(), json!(m.stress_error_l2));
    out.insert("stress_error_max".into(), json!(m.stress_error_max));
    out.insert("stress_error_rtheta".into(), json!(m.stress_error_rtheta));
    out.insert("pressure_error".into(), json!(m.pressure_error));
    out.insert("inner_pressure".into(), json!(pressure));
    out.insert("u_inner".into(), json!(u.inner));
    out.insert("u_inner_exact".into(), json!(u.inner_exact));
    out.insert("u_inner_error".into(), json!(rel(u.inner, u.inner_exact)));
    out.insert("u_outer".into(), json!(u.outer));
    out.insert("u_outer_exact".into(), json!(u.outer_exact));
    out.insert("u_outer_error".into(), json!(rel(u.outer, u.outer_exact)));
    out
}

/// One particle of the σ(r) profile.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, Deserialize)]
pub struct ProfileRow {
    /// Current radius (m).
    pub r: f64,
    /// Particle σ_r (Pa).
    pub sigma_r: f64,
    /// Particle σ_θ (Pa).
    pub sigma_theta: f64,
    /// Lamé σ_r(r) (Pa).
    pub exact_sigma_r: f64,
    /// Lamé σ_θ(r) (Pa).
    pub exact_sigma_theta: f64,
}

/// The particles of the row nearest the x-axis (those within `row_half_width` of the
/// smallest y − c_y), sorted by radius, with their stresses and the exact ones.
pub fn sigma_profile(
    spec: &CylinderSpec,
    pressure: f64,
    x: &[DVec3],
    stress: &[DMat3],
    row_half_width: f64,
) -> Vec<ProfileRow> {
    let ex = spec.exact(pressure);
    let y_min = x
        .iter()
        .map(|p| p.y - spec.center.y)
        .fold(f64::INFINITY, f64::min);
    let mut rows: Vec<ProfileRow> = x
        .iter()
        .zip(stress)
        .filter(|(p, _)| p.y - spec.center.y < y_min + row_half_width)
        .map(|(p, s)| {
            let (r, n) = spec.polar(*p);
            let (sr, st) = polar_stress(s, n);
            ProfileRow {
                r,
                sigma_r: sr,
                sigma_theta: st,
                exact_sigma_r: ex.sigma_r(r),
                exact_sigma_theta: ex.sigma_theta(r),
            }
        })
        .collect();
    rows.sort_by(|a, b| a.r.total_cmp(&b.r));
    rows
}

/// The profile as CSV (SI units).
pub fn profile_csv(rows: &[ProfileRow]) -> String {
    let mut s =
        String::from("r_m,sigma_r_pa,sigma_theta_pa,exact_sigma_r_pa,exact_sigma_theta_pa\n");
    for p in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            p.r, p.sigma_r, p.sigma_theta, p.exact_sigma_r, p.exact_sigma_theta
        );
    }
    s
}

/// The profile as an SVG plot: particle σ_r and σ_θ (MPa, markers) against r, with the Lamé
/// curves for bore pressure `pressure` over [r_i, r_o]; axes, ticks and a legend.
pub fn profile_svg(rows: &[ProfileRow], spec: &CylinderSpec, pressure: f64, title: &str) -> String {
    let ex = spec.exact(pressure);
    let (ri, ro) = (spec.inner_radius, spec.outer_radius);
    let mpa = 1e-6;
    let curve = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|k| {
                let r = ri + (ro - ri) * k as f64 / 100.0;
                (r, f(r) * mpa)
            })
            .collect()
    };
    let series = |label: &str, points: Vec<(f64, f64)>, mark, color| plot::Series {
        label: label.into(),
        points,
        mark,
        color,
    };
    let panel = plot::Panel {
        x_label: "radius r (m)".into(),
        y_label: "stress (MPa)".into(),
        series: vec![
            series("σ_r, Lamé", curve(&|r| ex.sigma_r(r)), plot::Mark::Line, 0),
            series(
                "σ_θ, Lamé",
                curve(&|r| ex.sigma_theta(r)),
                plot::Mark::Line,
                1,
            ),
            series(
                "σ_r, particles",
                rows.iter().map(|p| (p.r, p.sigma_r * mpa)).collect(),
                plot::Mark::Circles,
                0,
            ),
            series(
                "σ_θ, particles",
                rows.iter().map(|p| (p.r, p.sigma_theta * mpa)).collect(),
                plot::Mark::Squares,
                1,
            ),
        ],
    };
    plot::linear_plot(title, &panel, (640, 440)).unwrap_or_else(|e| {
        format!("<svg xmlns=\"http://www.w3.org/2000/svg\"><text x=\"10\" y=\"20\">plot failed: {e}</text></svg>\n")
    })
}

/// The `cylinder` analysis of the MPM twin (`cylinder-mpm`: bore pressure from the scene's
/// pressure load as applied in the last step) and of the coupled `cylinder` (bore pressure
/// measured in its inner gas, `gas` in the table).
pub struct Cylinder {
    spec: CylinderSpec,
    params: CylinderParams,
    end_time: f64,
    /// E_Σ at the start of the closing window (t ≥ end − window), if reached.
    window_start_error: Option<(f64, f64)>,
    rows: Vec<ProfileRow>,
    pressure: f64,
    p_ref: f64,
}

impl Cylinder {
    /// From the scene's analysis table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let (spec, params) = CylinderSpec::from_scene(scene)?;
        if !(params.sample_window > 0.0 && params.sample_window < scene.end_time) {
            return Err(SceneError::new(
                "analysis.sample_window",
                format!(
                    "must be in (0, end_time = {} s), got {}",
                    scene.end_time, params.sample_window
                ),
            ));
        }
        Ok(Self {
            spec,
            params,
            end_time: scene.end_time,
            window_start_error: None,
            rows: Vec::new(),
            pressure: f64::NAN,
            p_ref: scene.reference_pressure,
        })
    }

    /// The solid's particles, their spacing and the bore pressure applied in the last step.
    fn state<'w>(&self, world: &'w World) -> Option<(&'w Particles, f64, f64)> {
        for e in world.iter_entities() {
            let (Some(m), Some(p), Some(l)) = (
                e.get::<Material>(),
                e.get::<Particles>(),
                e.get::<ParticleLayout>(),
            ) else {
                continue;
            };
            if m.index != self.params.material {
                continue;
            }
            let pressure = match self.params.gas {
                Some(gas) => super::coupled::gas_gauge_pressure(world, gas, 0.99, self.p_ref)
                    .unwrap_or(f64::NAN),
                None => e
                    .get::<SurfacePressureLoads>()
                    .and_then(|s| s.loads.first())
                    .map_or(f64::NAN, |load| load.applied),
            };
            return Some((p, 2.0 * l.half_width.y, pressure));
        }
        None
    }
}

impl Analysis for Cylinder {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(&self.window_start_error, &self.rows, &self.pressure))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (window_start_error, rows, pressure): (Option<(f64, f64)>, Vec<ProfileRow>, f64) =
            super::decode_state(bytes)?;
        self.window_start_error = window_start_error;
        self.rows = rows;
        self.pressure = pressure;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        if self.window_start_error.is_some() {
            return;
        }
        let t = world.resource::<SimClock>().time;
        if t < self.end_time - self.params.sample_window {
            return;
        }
        if let Some((p, _, pressure)) = self.state(world) {
            let m = stress_metrics(&self.spec, pressure, &p.x, &p.stress);
            self.window_start_error = Some((t, m.stress_error));
        }
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let mut out = Map::new();
        let Some((p, spacing, pressure)) = self.state(world) else {
            out.insert("stress_error".into(), json!(f64::NAN));
            return out;
        };
        self.pressure = pressure;
        let m = stress_metrics(&self.spec, pressure, &p.x, &p.stress);
        self.rows = sigma_profile(&self.spec, pressure, &p.x, &p.stress, 0.5 * spacing);
        let (kinetic, strain) = super::mpm::solid_energies(world);
        let ratio = kinetic / strain;
        let t_end = world.resource::<SimClock>().time;
        let change = self.window_start_error.map_or(f64::NAN, |(_, e0)| {
            (m.stress_error - e0).abs() / m.stress_error
        });
        out.append(&mut solid_metrics(&self.spec, pressure, p, spacing));
        out.insert("kinetic_energy".into(), json!(kinetic));
        out.insert("strain_energy".into(), json!(strain));
        out.insert("kinetic_to_strain_energy".into(), json!(ratio));
        out.insert(
            "stress_error_window_start".into(),
            json!(self.window_start_error.map(|(t, _)| t)),
        );
        out.insert("stress_error_window_change".into(), json!(change));
        out.insert("quasi_static_kinetic".into(), json!(ratio < 1e-6));
        out.insert("quasi_static_error_change".into(), json!(change < 0.01));
        out.insert("quasi_static".into(), json!(ratio < 1e-6 && change < 0.01));
        out.insert("sample_time".into(), json!(t_end));
        out
    }

    fn write_files(&self, dir: &Path) -> std::io::Result<()> {
        let title = format!(
            "σ_r, σ_θ along the row nearest y = 0 against Lamé (P = {:.4} MPa)",
            self.pressure * 1e-6
        );
        let files = [
            ("sigma_profile.csv", profile_csv(&self.rows)),
            (
                "sigma_profile.svg",
                profile_svg(&self.rows, &self.spec, self.pressure, &title),
            ),
        ];
        for (name, text) in files {
            let path = dir.join(name);
            crate::output::at_path(&path, mpmice_engine::io::write_atomic(&path, text))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> CylinderSpec {
        CylinderSpec {
            center: DVec3::ZERO,
            inner_radius: 0.5,
            outer_radius: 1.0,
            youngs_modulus: 2e11,
            poisson_ratio: 0.3,
        }
    }

    /// A stress field built in polar components (not through the exact module's formulas).
    fn cartesian(sr: f64, st: f64, sz: f64, theta: f64) -> DMat3 {
        let (c, s) = (theta.cos(), theta.sin());
        let n = DVec3::new(c, s, 0.0);
        let t = DVec3::new(-s, c, 0.0);
        sr * DMat3::from_cols(n * n.x, n * n.y, n * n.z)
            + st * DMat3::from_cols(t * t.x, t * t.y, t * t.z)
            + DMat3::from_diagonal(DVec3::new(0.0, 0.0, sz))
    }

    #[test]
    fn errors_vanish_on_the_exact_field_and_see_a_uniform_offset() {
        let (ri, ro, p, nu) = (0.5, 1.0, 3.0e6, 0.3);
        // A = P r_i²/(r_o² − r_i²) = P/3 for these radii, written out here.
        let a = p / 3.0;
        let (mut x, mut s, mut s_off) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..50 {
            let r = ri + (ro - ri) * (k as f64 + 0.5) / 50.0;
            let th = 1.3 * k as f64 / 50.0;
            x.push(DVec3::new(r * th.cos(), r * th.sin(), 0.0));
            let (sr, st) = (a * (1.0 - ro * ro / (r * r)), a * (1.0 + ro * ro / (r * r)));
            s.push(cartesian(sr, st, nu * (sr + st), th));
            s_off.push(cartesian(sr + 0.02 * p, st, nu * (sr + st), th));
        }
        let m = stress_metrics(&spec(), p, &x, &s);
        assert!(m.stress_error < 1e-12, "{m:?}");
        assert!(m.stress_error_rtheta < 1e-12 && m.pressure_error < 1e-12);
        // σ_r off by 0.02 P everywhere: E_Σ = E_rθ = 0.02 P/(2P) = 0.01, E_p = 0.02/3.
        let m = stress_metrics(&spec(), p, &x, &s_off);
        assert!((m.stress_error - 0.01).abs() < 1e-12, "{m:?}");
        assert!((m.stress_error_rtheta - 0.01).abs() < 1e-12);
        assert!((m.pressure_error - 0.02 / 3.0).abs() < 1e-12);
        assert!((m.stress_error_max - 0.01).abs() < 1e-12);
        let rows = sigma_profile(&spec(), p, &x, &s, 0.01);
        assert_eq!(
            rows.len(),
            1,
            "only the particle at θ = 0 is on the lowest row"
        );
        assert!(profile_svg(&rows, &spec(), p, "t").contains("</svg>"));
    }
}
