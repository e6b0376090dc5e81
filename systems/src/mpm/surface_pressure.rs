//! A ramped gauge pressure on a solid's surface (scene `[[loads]] type = "pressure"`, effect
//! `surface_pressure`): the traction t = −P(t) n on the body's surface r = R around a
//! pressurised disk |x − c| < R, applied as an external nodal force of the MPM momentum
//! equation, f_ext,i = Σ_p S_ip f_p, with a_i += f_ext,i/m_i and v*_i += Δt f_ext,i/m_i
//! (Eq. 8 with the external force the paper's Eq. 7 leaves out).
//!
//! # Method: a traction force per surface particle
//!
//! * **Surface pieces and their particles.** The loaded surface is the part of the circle
//!   inside the domain (a quarter for the symmetric cylinder). The lines of the particle
//!   lattice (the sub-cells of side h_p = Δx/particles per cell that seeding fills, one
//!   particle each: `crate::seeding`) cut it into pieces, each inside one sub-cell. A piece
//!   is carried by the particle of its sub-cell (the one whose reference position X_p lies
//!   in it): the particle whose material the piece bounds. A piece in a sub-cell without a
//!   particle (the centre rule leaves a sub-cell whose centre is in the disk empty although
//!   the circle crosses it) goes to the particle nearest to the piece's midpoint. Both
//!   layouts are one rule: for the centre rule's lattice the sub-cell of a point is the
//!   Voronoi cell of its lattice point, so every piece goes to its nearest particle; for
//!   the clipped fill the cut sub-cell's particle sits at its overlap's centroid and carries
//!   the exact arc that bounds its overlap. The surface particles are those carrying a piece.
//! * **Force.** f_p = P(t) A_p ê_p, ê_p = ∫ r̂ dθ/|∫ r̂ dθ| over the particle's pieces: the
//!   pressure pushes the body away from the cavity (the body's outward normal at the bore is
//!   −r̂, so t = −P(−r̂) = P r̂). Area and direction are the reference ones (nominal traction,
//!   consistent with the small-strain Lamé solution the cylinder is checked against: the
//!   bore's area changes by u/R ≈ 3·10⁻⁴ there, and its points move radially). The
//!   direction is the pieces' own, not r̂ at the particle: a piece handed to a neighbouring
//!   particle keeps its normal (with r̂ at the particle, Σ f missed P R (1, 1) by −2.9·10⁻³
//!   on the centre rule's lattice at 24 cells).
//! * **Area A_p: the arcs of its pieces**, A_p = R Σ Δθ_piece · (slab thickness). The pieces
//!   tile the loaded arcs, so Σ_p |f_p| = P·R·Θ·thickness exactly. Rejected before: the
//!   per-particle area V_p/h_p (the layer's particle count fluctuates with the lattice, so
//!   the total load is off by +12 % at 24 cells and +6 % at 48 on the quarter bore), equal
//!   shares of the exact total (lattice aliasing makes the load per unit arc non-uniform),
//!   and the arc nearest in angle among the particles within h_p of the circle
//!   (R ≤ |X_p − c| < R + h_p): built for the centre rule's lattice, it gave clipped
//!   particles a second, deeper layer of loaded particles and the bore displacement of the
//!   clipped twin was 1.46 % short at 24 cells (0.82 % with the pieces).
//! * **Scatter.** f_p is spread to the nodes with the material's shape functions (uGIMP or
//!   linear), as the internal force is, and accelerates the nodes by the same light-node
//!   rule as f_int (`forces::node_acceleration`). The velocity BCs are then re-applied to v* (the
//!   symmetry planes of the quarter cylinder take the normal component out again).
//!
//! The system runs in the `Solid` part of the step that forms a_i and v*_i, right after that
//! system (step 1 without fluids, step 8 with them, before the coupling reads v*). It touches only the ~10² surface particles and their nodes, serially, and is
//! scheduled only when the scene declares the effect: other scenes do not run it.
//!
//! Ramp: P(t) = P·ρ(t/t_ramp) with the scene's `ramp` shape (cosine by default, see
//! `RampShape`), evaluated at the start of the step (explicit, like the internal force).

use super::forces::constrain_updated_velocity;
use super::shape::Stencil;
use super::{ForcePath, MpmScratch, MpmStencil};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{Material, NodeFields, ParticleLayout, Particles};
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::grid::Grid;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::{LoadSpec, RampShape, Scene};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
use std::f64::consts::TAU;

/// One pressure load on one material, with its surface particles resolved at setup.
#[derive(Clone, Debug)]
pub struct PressureLoad {
    /// Centre of the pressurised disk (m; only x and y count).
    pub center: DVec3,
    /// Radius of the loaded surface R (m).
    pub radius: f64,
    /// Full gauge pressure P (Pa).
    pub pressure: f64,
    /// Rise time t_ramp (s).
    pub ramp_time: f64,
    /// Shape of the rise.
    pub ramp: RampShape,
    /// Indices of the surface particles.
    pub particles: Vec<usize>,
    /// Surface area A_p each represents (m²: arc length × slab thickness), same order.
    pub area: Vec<f64>,
    /// The direction ê_p of its force: the mean outward normal of the cavity over its
    /// pieces, ∫ r̂ dθ / |∫ r̂ dθ| (reference configuration), same order.
    pub direction: Vec<DVec3>,
    /// The gauge pressure applied in the last step (Pa).
    pub applied: f64,
}

impl PressureLoad {
    /// P(t) (Pa).
    pub fn pressure_at(&self, t: f64) -> f64 {
        self.pressure * self.ramp.fraction(t, self.ramp_time)
    }
}

/// The pressure loads of one solid material (a component on its entity).
#[derive(Component, Clone, Debug, Default)]
pub struct SurfacePressureLoads {
    /// The loads.
    pub loads: Vec<PressureLoad>,
    /// Nodes that received external force in the last step (zeroed before the next).
    touched: Vec<usize>,
}

/// The angular intervals [start, end] (end > start, radians, start in [0, 2π)) of the circle
/// (c, R) lying inside the box [lower, upper] in x–y; `None` when the whole circle is inside.
pub fn arcs_inside(c: DVec3, radius: f64, lower: DVec3, upper: DVec3) -> Option<Vec<[f64; 2]>> {
    let mut cuts = Vec::new();
    for (axis, plane) in [(0, lower.x), (0, upper.x), (1, lower.y), (1, upper.y)] {
        let q = (plane - c[axis]) / radius;
        if q.abs() < 1.0 {
            let (a, b) = if axis == 0 {
                (q.acos(), -q.acos())
            } else {
                (q.asin(), std::f64::consts::PI - q.asin())
            };
            cuts.push(a.rem_euclid(TAU));
            cuts.push(b.rem_euclid(TAU));
        }
    }
    let tol = 1e-12 * radius;
    let inside = |theta: f64| {
        let p = c + radius * DVec3::new(theta.cos(), theta.sin(), 0.0);
        (0..2).all(|d| p[d] >= lower[d] - tol && p[d] <= upper[d] + tol)
    };
    cuts.sort_by(f64::total_cmp);
    cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-14);
    if cuts.is_empty() {
        return if inside(0.0) { None } else { Some(Vec::new()) };
    }
    let n = cuts.len();
    let arcs = (0..n)
        .map(|k| {
            let a = cuts[k];
            let b = if k + 1 < n {
                cuts[k + 1]
            } else {
                cuts[0] + TAU
            };
            [a, b]
        })
        .filter(|[a, b]| b > a && inside(0.5 * (a + b)))
        .collect();
    Some(arcs)
}

/// The angles in (a, b) where the circle (c, R) crosses the lattice lines
/// x = lower.x + k h.x and y = lower.y + k h.y, sorted, with a and b at the ends.
pub fn lattice_crossings(
    c: DVec3,
    radius: f64,
    lower: DVec3,
    h: DVec3,
    [a, b]: [f64; 2],
) -> Vec<f64> {
    let mut t = vec![a, b];
    for axis in 0..2 {
        let lo = ((c[axis] - radius - lower[axis]) / h[axis]).floor() as i64;
        let hi = ((c[axis] + radius - lower[axis]) / h[axis]).ceil() as i64;
        for k in lo..=hi {
            let q = (lower[axis] + k as f64 * h[axis] - c[axis]) / radius;
            if q.abs() >= 1.0 {
                continue;
            }
            let (u, v) = if axis == 0 {
                (q.acos(), -q.acos())
            } else {
                (q.asin(), std::f64::consts::PI - q.asin())
            };
            for w in [u, v] {
                // the crossing's angle in the turn starting at a
                let w = a + (w - a).rem_euclid(TAU);
                if w > a && w < b {
                    t.push(w);
                }
            }
        }
    }
    t.sort_by(f64::total_cmp);
    t.dedup_by(|x, y| (*x - *y).abs() < 1e-14);
    t
}

/// Resolve the surface particles and their areas of one load: the loaded arcs cut into
/// pieces by the sub-cell lattice (spacing `h`), each piece carried by the particle of its
/// sub-cell, else by the particle nearest to the piece's midpoint.
fn resolve(
    k: usize,
    spec: &LoadSpec,
    p: &Particles,
    h: DVec3,
    grid: &Grid,
) -> Result<PressureLoad, SceneError> {
    let LoadSpec::Pressure {
        center,
        radius,
        pressure,
        ramp_time,
        ramp,
        ..
    } = spec;
    let c = DVec3::new(center[0], center[1], 0.0);
    let r = *radius;
    let field = |key: &str| format!("loads[{k}].{key}");
    let sub_cell = |x: DVec3| [0, 1].map(|d| ((x[d] - grid.lower[d]) / h[d]).floor() as i64);
    // the particles outside the disk within two sub-cells of the circle can carry a piece
    let reach = 2.0 * h.x.max(h.y);
    let near: Vec<usize> = (0..p.len())
        .filter(|&i| {
            let rho = (DVec3::new(p.x0[i].x, p.x0[i].y, 0.0) - c).length();
            rho >= r && rho < r + reach
        })
        .collect();
    if near.is_empty() {
        return Err(SceneError::new(
            field("radius"),
            format!(
                "no particle of the material lies in {r} m ≤ |x − center| < {} m (the material must lie outside the pressurised disk, touching it)",
                r + reach
            ),
        ));
    }
    let arcs = arcs_inside(c, r, grid.lower, grid.upper()).unwrap_or_else(|| vec![[0.0, TAU]]);
    let mut area_of = vec![0.0; near.len()];
    let mut normal_of = vec![DVec3::ZERO; near.len()];
    let thickness = grid.dx.z;
    for arc in arcs {
        let t = lattice_crossings(c, r, grid.lower, h, arc);
        for w in t.windows(2) {
            let mid = 0.5 * (w[0] + w[1]);
            let q = c + r * DVec3::new(mid.cos(), mid.sin(), 0.0);
            let cell = sub_cell(q);
            let distance = |j: &usize| (p.x0[near[*j]].truncate() - q.truncate()).length();
            let own = (0..near.len())
                .filter(|j| sub_cell(p.x0[near[*j]]) == cell)
                .min_by(|a, b| distance(a).total_cmp(&distance(b)));
            let carrier =
                own.or_else(|| (0..near.len()).min_by(|a, b| distance(a).total_cmp(&distance(b))));
            if let Some(j) = carrier {
                area_of[j] += r * (w[1] - w[0]) * thickness;
                // ∫ r̂ dθ over the piece
                normal_of[j] += DVec3::new(w[1].sin() - w[0].sin(), w[0].cos() - w[1].cos(), 0.0);
            }
        }
    }
    let carriers: Vec<usize> = (0..near.len()).filter(|&j| area_of[j] > 0.0).collect();
    let particles: Vec<usize> = carriers.iter().map(|&j| near[j]).collect();
    let area: Vec<f64> = carriers.iter().map(|&j| area_of[j]).collect();
    let direction: Vec<DVec3> = carriers
        .iter()
        .map(|&j| normal_of[j].normalize_or_zero())
        .collect();
    if particles.is_empty() {
        return Err(SceneError::new(
            field("center"),
            "the loaded circle lies outside the domain".to_string(),
        ));
    }
    Ok(PressureLoad {
        center: c,
        radius: r,
        pressure: *pressure,
        ramp_time: *ramp_time,
        ramp: *ramp,
        particles,
        area,
        direction,
        applied: 0.0,
    })
}

/// Resolve the scene's loads onto their materials and schedule the system right after the
/// one that forms v*_i (call after `mpm::schedule`).
pub fn schedule(b: &mut SimBuilder, scene: &Scene, path: ForcePath) -> Result<(), SceneErrors> {
    let grid = scene.grid();
    let mut errs = Vec::new();
    let mut per_entity: Vec<(Entity, Vec<PressureLoad>)> = Vec::new();
    let mut q = b
        .world
        .query::<(Entity, &Material, &Particles, &ParticleLayout)>();
    let faces = scene.domain.boundaries.as_array();
    if !scene.loads.is_empty() && !super::periodic::PeriodicNodes::new(&grid, &faces).is_empty() {
        return Err(SceneErrors(vec![SceneError::new(
            "loads",
            "pressure loads are not supported on a grid with periodic boundaries; use symmetry, wall, zero_gradient or dirichlet faces",
        )]));
    }
    for (k, spec) in scene.loads.iter().enumerate() {
        let LoadSpec::Pressure { material, .. } = spec;
        let Some((e, _, p, layout)) = q.iter(&b.world).find(|(_, m, _, _)| m.index == *material)
        else {
            errs.push(SceneError::new(
                format!("loads[{k}].material"),
                format!("material {material} is not a solid with particles"),
            ));
            continue;
        };
        // the sub-cell lattice: spacing h_p = 2 × half-width per axis
        match resolve(k, spec, p, 2.0 * layout.half_width, &grid) {
            Ok(load) => match per_entity.iter_mut().find(|(x, _)| *x == e) {
                Some((_, v)) => v.push(load),
                None => per_entity.push((e, vec![load])),
            },
            Err(err) => errs.push(err),
        }
    }
    if !errs.is_empty() {
        return Err(SceneErrors(errs));
    }
    for (e, loads) in per_entity {
        b.world.entity_mut(e).insert(SurfacePressureLoads {
            loads,
            touched: Vec::new(),
        });
    }
    let step = match path {
        ForcePath::Fused => Step::ParticlesToGrid,
        ForcePath::Split => Step::AccumulateSources,
    };
    let MpmStencil { width, .. } = *b.world.resource::<MpmStencil>();
    // Scenes with loads are 2D (`Scene::validate`).
    if width == 2 {
        b.add(step, Part::Solid, apply_surface_pressure::<2, 2>);
    } else {
        b.add(step, Part::Solid, apply_surface_pressure::<2, 3>);
    }
    Ok(())
}

/// The surface-pressure system for `D` active axes and stencil width `N`: f_ext,i = Σ_p S_ip
/// P(t) A_p r̂_p, a_i += f_ext,i/m_i, v*_i += Δt f_ext,i/m_i, then the velocity BCs on v*.
pub fn apply_surface_pressure<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    mut sanity: Option<ResMut<super::sanity::SolidSanity>>,
    mut q: Query<(
        &Particles,
        &mut NodeFields,
        &MpmScratch,
        &mut SurfacePressureLoads,
    )>,
) {
    let dt = clock.dt;
    for (p, mut nodes, scratch, mut loads) in &mut q {
        let nodes = &mut *nodes;
        let SurfacePressureLoads { loads, touched } = &mut *loads;
        for &n in touched.iter() {
            nodes.f_ext[n] = DVec3::ZERO;
        }
        touched.clear();
        let geom = &scratch.geom;
        let strides = geom.strides;
        for load in loads.iter_mut() {
            let pressure = load.pressure_at(clock.time);
            load.applied = pressure;
            for ((&i, &a), &e) in load.particles.iter().zip(&load.area).zip(&load.direction) {
                let x = p.x[i];
                let f = (pressure * a) * e;
                let st = Stencil::<N>::new::<D>(x, geom);
                let origin =
                    st.base[0] * strides[0] + st.base[1] * strides[1] + st.base[2] * strides[2];
                st.for_each::<D>(strides, |off, w, _| {
                    let n = origin + off;
                    nodes.f_ext[n] += w * f;
                    touched.push(n);
                });
            }
        }
        touched.sort_unstable();
        touched.dedup();
        for &n in touched.iter() {
            let m = nodes.mass[n];
            // the light-node rule of the internal force (`forces::node_acceleration`): with
            // linear shapes a light node is accelerated as if it had the mass m_light
            if m > scratch.tiny_mass || (N == 2 && m > 0.0) {
                let da = nodes.f_ext[n] / m.max(scratch.tiny_mass);
                nodes.acc[n] += da;
                nodes.vel_new[n] += dt * da;
            }
        }
        constrain_updated_velocity(&grid.0, &scratch.constraints, nodes, dt);
        if let Some(s) = sanity.as_deref_mut() {
            s.load_work += load_work::<D, N>(loads, p, nodes, geom, dt);
        }
    }
}

/// The work of the loads in this step, Σ_p f_p·Δx_p with the displacement Δx_p = Δt Σ_i S_ip
/// v*_i the particle update gives their particles (for the energy budget, `mpm::sanity`).
fn load_work<const D: usize, const N: usize>(
    loads: &[PressureLoad],
    p: &Particles,
    nodes: &NodeFields,
    geom: &super::shape::ShapeGeom,
    dt: f64,
) -> f64 {
    let strides = geom.strides;
    let mut work = 0.0;
    for load in loads {
        for ((&i, &a), &e) in load.particles.iter().zip(&load.area).zip(&load.direction) {
            let x = p.x[i];
            let f = (load.applied * a) * e;
            let st = Stencil::<N>::new::<D>(x, geom);
            let origin =
                st.base[0] * strides[0] + st.base[1] * strides[1] + st.base[2] * strides[2];
            let mut v = DVec3::ZERO;
            st.for_each::<D>(strides, |off, w, _| v += w * nodes.vel_new[origin + off]);
            work += dt * f.dot(v);
        }
    }
    work
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_circle_at_the_corner_is_one_quarter_arc() {
        let arcs = arcs_inside(DVec3::ZERO, 0.5, DVec3::ZERO, DVec3::new(1.2, 1.2, 1.0)).unwrap();
        assert_eq!(arcs.len(), 1);
        assert!(arcs[0][0].abs() < 1e-15);
        assert!((arcs[0][1] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let whole = arcs_inside(
            DVec3::splat(0.6),
            0.5,
            DVec3::ZERO,
            DVec3::new(1.2, 1.2, 1.0),
        );
        assert!(whole.is_none());
    }
}
