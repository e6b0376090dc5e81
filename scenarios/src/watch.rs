//! The invariants of validation.md §3.0, checked after every step of a scene that asks for
//! them (`watch_invariants = true`; every built-in `hard-case:` scene does). The first
//! violation stops the run with a diagnosis naming the step, the invariant, the material and
//! the cell or particle — a hard case either stays physically sane or says where it stopped
//! being so; it never ends `ok` with garbage.
//!
//! Checked on every step (interior cells; every particle):
//! * finiteness of every cell field and particle position, velocity, F;
//! * positivity: cell mass ≥ 0, T > 0, specific volume > 0, 0 ≤ θ ≤ 1 (to
//!   [`CLOSURE_TOLERANCE`]), particle mass > 0, volume > 0, J = det F > 0;
//! * closure |Σ_m θ_m − 1| ≤ [`CLOSURE_TOLERANCE`] in every cell;
//! * no cell's step-5 pressure clamped to the floor (a clamp means the volume-flux
//!   divergence asked for a non-positive pressure);
//! * no cell's pressure equilibration at its iteration cap;
//! * mass per material, in a closed domain (no inflow, outflow or prescribed face): relative
//!   change ≤ [`MASS_TOLERANCE`] per 1000 steps (at least that much at any step);
//! * the time step never below [`DT_COLLAPSE`] × the first step's.
//!
//! The equilibration's iteration counts are gathered into a histogram: the report gives the
//! median, the 99th percentile and the maximum (§3.0: median ≤ 5, 99th percentile ≤ 20).

use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, Particles, Phase, SharedCells};
use mpmice_engine::grid::Grid;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::{FaceBc, Scene};
use mpmice_systems::ice::equilibrium::MAX_EQUILIBRIUM_ITERATIONS;
use mpmice_systems::ice::fields::PressureClamps;
use serde_json::{Map, Value, json};

/// |Σθ − 1| and the θ range are held to this (validation.md §3.0: 1e-12).
pub const CLOSURE_TOLERANCE: f64 = 1e-12;
/// Relative mass change allowed per 1000 steps in a closed domain (§3.0).
pub const MASS_TOLERANCE: f64 = 1e-12;
/// The smallest allowed Δt, as a fraction of the first step's (§3.0).
pub const DT_COLLAPSE: f64 = 1e-3;

/// A broken invariant: where and what.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// Step after which it was found.
    pub step: u64,
    /// Which invariant (e.g. `closure`, `positivity`).
    pub invariant: &'static str,
    /// Material, cell or particle, and the value.
    pub detail: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "invariant `{}` broken after step {}: {}",
            self.invariant, self.step, self.detail
        )
    }
}

/// The per-step watch of one run.
pub struct InvariantWatch {
    closed: bool,
    dt0: Option<f64>,
    mass0: Vec<f64>,
    clamped_cells: u64,
    max_closure_error: f64,
    min_dt_ratio: f64,
    max_mass_change: f64,
    iteration_histogram: Vec<u64>,
    steps_checked: u64,
}

/// Is every face of the scene's domain closed to mass (no inflow, outflow or prescribed
/// state)?
fn is_closed(scene: &Scene) -> bool {
    scene
        .domain
        .boundaries
        .as_array()
        .iter()
        .take(2 * scene.dimension)
        .all(|f| matches!(f, FaceBc::Symmetry | FaceBc::Wall | FaceBc::Periodic))
}

impl InvariantWatch {
    /// A watch for `scene` (the mass invariant applies if its domain is closed).
    pub fn new(scene: &Scene) -> Self {
        Self {
            closed: is_closed(scene),
            dt0: None,
            mass0: Vec::new(),
            clamped_cells: 0,
            max_closure_error: 0.0,
            min_dt_ratio: 1.0,
            max_mass_change: 0.0,
            iteration_histogram: vec![0; MAX_EQUILIBRIUM_ITERATIONS as usize + 1],
            steps_checked: 0,
        }
    }

    /// Check the state after a step (or the initial state).
    pub fn check(&mut self, world: &World) -> Result<(), Violation> {
        let clock = world.resource::<SimClock>().clone();
        let grid = &world.resource::<GridRes>().0;
        let fail = |invariant, detail: String| Violation {
            step: clock.step,
            invariant,
            detail,
        };
        let mut sum_theta = vec![0.0; grid.num_cells()];
        let mut masses = Vec::new();
        let mut mats: Vec<_> = world
            .iter_entities()
            .filter_map(|e| Some((e.get::<Material>()?, e)))
            .collect();
        mats.sort_by_key(|(m, _)| m.index);
        for (mat, e) in &mats {
            if let Some(cf) = e.get::<CellFields>() {
                check_cells(grid, &mat.name, cf, &mut sum_theta)
                    .map_err(|d| fail("positivity", d))?;
            }
            if let Some(p) = e.get::<Particles>() {
                check_particles(&mat.name, p).map_err(|d| fail("positivity", d))?;
            }
            masses.push(match mat.phase {
                Phase::Solid => e.get::<Particles>().map_or(0.0, |p| p.mass.iter().sum()),
                Phase::Fluid => e
                    .get::<CellFields>()
                    .map_or(0.0, |c| grid.interior_cells().map(|i| c.mass[i]).sum()),
            });
        }
        if mats.iter().any(|(_, e)| e.get::<CellFields>().is_some()) {
            for c in grid.interior_cells() {
                let err = (sum_theta[c] - 1.0).abs();
                self.max_closure_error = self.max_closure_error.max(err);
                if err.is_nan() || err > CLOSURE_TOLERANCE {
                    return Err(fail(
                        "closure",
                        format!(
                            "cell {:?}: Σθ − 1 = {:e} (allowed ±{CLOSURE_TOLERANCE:e})",
                            grid.cell_ijk(c),
                            sum_theta[c] - 1.0
                        ),
                    ));
                }
            }
        }
        if let Some(s) = world.get_resource::<SharedCells>() {
            self.check_equilibration(grid, s)
                .map_err(|d| fail("equilibration", d))?;
        }
        if let Some(c) = world.get_resource::<PressureClamps>() {
            if c.cells > self.clamped_cells {
                return Err(fail(
                    "pressure floor",
                    format!(
                        "{} cell(s) clamped to the pressure floor in this step{}",
                        c.cells - self.clamped_cells,
                        c.latest_cell.map_or(String::new(), |(cell, p)| format!(
                            "; the first, cell {:?}: step 5 asked for P = {p:e} Pa",
                            grid.cell_ijk(cell)
                        ))
                    ),
                ));
            }
            self.clamped_cells = c.cells;
        }
        self.check_mass(&mats, &masses, clock.step)
            .map_err(|d| fail("mass", d))?;
        self.check_time_step(clock.dt, clock.step)
            .map_err(|d| fail("time step", d))?;
        self.steps_checked += 1;
        Ok(())
    }

    fn check_equilibration(&mut self, grid: &Grid, s: &SharedCells) -> Result<(), String> {
        for c in grid.interior_cells() {
            let it = s.press_eq_iters[c];
            self.iteration_histogram[(it as usize).min(MAX_EQUILIBRIUM_ITERATIONS as usize)] += 1;
            if it >= MAX_EQUILIBRIUM_ITERATIONS {
                return Err(format!(
                    "cell {:?} reached the iteration cap ({MAX_EQUILIBRIUM_ITERATIONS})",
                    grid.cell_ijk(c)
                ));
            }
            if !s.press[c].is_finite() || !s.press_eq[c].is_finite() {
                return Err(format!(
                    "cell {:?}: pressure {} (equilibrium {})",
                    grid.cell_ijk(c),
                    s.press[c],
                    s.press_eq[c]
                ));
            }
        }
        Ok(())
    }

    fn check_mass(
        &mut self,
        mats: &[(&Material, EntityRef)],
        masses: &[f64],
        step: u64,
    ) -> Result<(), String> {
        if self.mass0.is_empty() {
            self.mass0 = masses.to_vec();
            return Ok(());
        }
        if !self.closed {
            return Ok(());
        }
        let allowed = MASS_TOLERANCE * (step as f64 / 1000.0).max(1.0);
        for ((mat, _), (m, m0)) in mats.iter().zip(masses.iter().zip(&self.mass0)) {
            let change = if *m0 > 0.0 { (m - m0) / m0 } else { 0.0 };
            self.max_mass_change = self.max_mass_change.max(change.abs());
            if change.is_nan() || change.abs() > allowed {
                return Err(format!(
                    "material `{}`: relative mass change {change:e} (allowed {allowed:e} after {step} steps)",
                    mat.name
                ));
            }
        }
        Ok(())
    }

    fn check_time_step(&mut self, dt: f64, step: u64) -> Result<(), String> {
        if step == 0 || dt <= 0.0 {
            return Ok(());
        }
        let dt0 = *self.dt0.get_or_insert(dt);
        let ratio = dt / dt0;
        self.min_dt_ratio = self.min_dt_ratio.min(ratio);
        if ratio.is_nan() || ratio < DT_COLLAPSE {
            return Err(format!(
                "Δt = {dt:e} s is {ratio:e} of the first step's {dt0:e} s (allowed ≥ {DT_COLLAPSE:e})"
            ));
        }
        Ok(())
    }

    /// The watch's record for `summary.json`'s invariants.
    pub fn report(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("steps_checked".into(), json!(self.steps_checked));
        m.insert("max_closure_error".into(), json!(self.max_closure_error));
        m.insert("min_time_step_ratio".into(), json!(self.min_dt_ratio));
        m.insert("closed_domain".into(), json!(self.closed));
        if self.closed {
            m.insert("max_mass_change".into(), json!(self.max_mass_change));
        }
        let total: u64 = self.iteration_histogram.iter().sum();
        if total > 0 {
            let quantile = |q: f64| {
                let target = (q * total as f64).ceil() as u64;
                let mut seen = 0;
                for (it, n) in self.iteration_histogram.iter().enumerate() {
                    seen += n;
                    if seen >= target.max(1) {
                        return it;
                    }
                }
                self.iteration_histogram.len() - 1
            };
            m.insert("press_eq_iterations_median".into(), json!(quantile(0.5)));
            m.insert("press_eq_iterations_p99".into(), json!(quantile(0.99)));
            let max = self.iteration_histogram.iter().rposition(|n| *n > 0);
            m.insert("press_eq_iterations_max".into(), json!(max));
        }
        m
    }
}

/// Positivity and finiteness of one material's interior cells; adds θ to `sum_theta`.
fn check_cells(
    grid: &Grid,
    name: &str,
    cf: &CellFields,
    sum_theta: &mut [f64],
) -> Result<(), String> {
    for c in grid.interior_cells() {
        let (m, t, v, th) = (cf.mass[c], cf.temp[c], cf.sp_vol[c], cf.vol_frac[c]);
        let finite = [m, t, v, th].iter().all(|x| x.is_finite()) && cf.vel[c].is_finite();
        let bad = if !finite {
            Some("non-finite")
        } else if m < 0.0 {
            Some("negative mass")
        } else if t <= 0.0 {
            Some("non-positive temperature")
        } else if v <= 0.0 {
            Some("non-positive specific volume")
        } else if !(-CLOSURE_TOLERANCE..=1.0 + CLOSURE_TOLERANCE).contains(&th) {
            Some("volume fraction outside [0, 1]")
        } else {
            None
        };
        if let Some(what) = bad {
            return Err(format!(
                "material `{name}`, cell {:?}: {what} (mass {m:e} kg, T {t:e} K, v {v:e} m³/kg, θ {th:e}, u {:?})",
                grid.cell_ijk(c),
                cf.vel[c]
            ));
        }
        sum_theta[c] += th;
    }
    Ok(())
}

/// Positivity and finiteness of one material's particles.
fn check_particles(name: &str, p: &Particles) -> Result<(), String> {
    for i in 0..p.len() {
        let j = p.def_grad[i].determinant();
        let finite = p.x[i].is_finite() && p.v[i].is_finite() && j.is_finite();
        let bad = if !finite {
            Some("non-finite state")
        } else if p.mass[i].is_nan() || p.mass[i] <= 0.0 {
            Some("non-positive mass")
        } else if p.vol[i].is_nan() || p.vol[i] <= 0.0 {
            Some("non-positive volume")
        } else if j <= 0.0 {
            Some("J = det F ≤ 0")
        } else {
            None
        };
        if let Some(what) = bad {
            return Err(format!(
                "material `{name}`, particle {}: {what} (x {:?}, v {:?}, J {j:e})",
                p.id[i], p.x[i], p.v[i]
            ));
        }
    }
    Ok(())
}
