//! A ramped gauge pressure on a solid's surface (scene `[[loads]] type = "pressure"`, effect
//! `surface_pressure`): the traction t = −P(t) n on the body's surface r = R around a
//! pressurised disk |x − c| < R, applied as an external nodal force of the MPM momentum
//! equation, a_i += f_ext,i/m_i and v*_i += Δt f_ext,i/m_i (Eq. 8 with the external force the
//! paper's Eq. 7 leaves out).
//!
//! # Method: the bore pressure carried into a surface layer
//!
//! * **Weak form.** The traction's nodal force is f_ext,i = ∫_Γ N_i t ds. For any pressure
//!   field p with p = P on the loaded surface Γ and p = 0 at depth δ (and on the rest of the
//!   body's boundary), the divergence theorem on the layer Λ = {R ≤ |x − c| < R + δ} turns it
//!   into volume integrals, f_ext,i = ∫_Λ (N_i b − p ∇N_i) dA with the body force b = −∇p,
//!   up to the pressure on the layer's ends where a symmetry plane cuts it (normal to that
//!   plane, so its symmetry condition takes it out of v* again). The MPM quadrature of the
//!   two integrals is the internal force's own: f_ext,i = Σ_p P(t) (S_ip B_p − J_p Π_p ∇S_ip),
//!   B_p = ∫_{Ω_p∩Λ} b dA/P and Π_p = ∫_{Ω_p∩Λ} p dA/P over the particle's region Ω_p (its
//!   sub-cell, `crate::seeding`), J_p = V_p/V_p⁰ (the pressure acts on the current volume,
//!   like σ_p). The p-term is what a layer particle under the isotropic stress −p I exerts on
//!   its nodes, so a node that only thin particles reach (a sliver that the bore cuts from a
//!   sub-cell, a few per cent of a particle's volume) is loaded in proportion to their
//!   volume and balanced by their stress −P I: loading such a particle with its whole arc
//!   piece (the previous rule) gave it σ_yy = −170 MPa, 9× the load, at 48 cells (issue #8).
//! * **Profile.** p = P (1 − s)², s = (|x − c| − R)/δ, so b = 2P(1 − s)/δ r̂ is continuous at
//!   the layer's inner edge s = 1, which cuts whole particles (no jump for the quadrature to
//!   alias), and δ = h_p, one particle spacing (the width a uGIMP particle smears over; at
//!   2 h_p the centre rule's bore displacement moved 1.5 % from Lamé at 24 cells). Area and
//!   directions are the reference ones (nominal, consistent with the small-strain Lamé
//!   solution the cylinder is checked against).
//! * **Integrals over Ω_p∩Λ.** Sampled at setup on a polar grid over the loaded arcs (the
//!   part of the circle inside the domain, `arcs_inside`, cut at the particle lattice's lines
//!   so no sample straddles a sub-cell edge in angle) with [`SAMPLES_PER_PIECE`] angles per
//!   piece and [`SAMPLES_PER_SPACING`] radii per h_p of depth; a sample goes to the particle of
//!   its sub-cell, else (the centre rule leaves a sub-cell whose centre is in the disk empty)
//!   to the nearest particle. For the clipped fill the sub-cell's particle is exactly the
//!   material there. Each sample carries the exact integrals over its polar cell, so
//!   Σ_p B_p = ∫_Λ b dA/P = (R + δ/3) ∫ r̂ dθ (× slab thickness) to round-off: the bore's
//!   R ∫ r̂ dθ plus the pressure δ/3 on each end of Λ.
//!   Rejected before: each arc piece's whole force on the particle of its sub-cell (the
//!   sliver spikes above); the load straight to the nodes, ∫_Γ N_i t ds with the tent
//!   functions (stress_error_max 2.17 at 48 cells, and under the centre rule 1 % of the load
//!   fell on massless nodes); the piece's force shared by volume over the particles of a layer
//!   without the p-term (the load acts too deep: bore displacement −1.0 % at 48 cells).
//! * **Scatter.** With the material's shape functions (uGIMP or linear), as the internal force,
//!   accelerating the nodes by the same light-node rule (`forces::node_acceleration`); the
//!   velocity BCs are then re-applied to v*. The load work of the energy budget is
//!   Σ_i f_ext,i·Δt v*_i, the same sum through the same stencils.
//!
//! The system runs in the `Solid` part of the step that forms a_i and v*_i, right after that
//! system (step 1 without fluids, step 8 with them, before the coupling reads v*). It touches
//! only the ~10² layer particles and their nodes, serially, and is scheduled only when the
//! scene declares the effect: other scenes do not run it.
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
use std::collections::BTreeMap;
use std::f64::consts::TAU;

/// Depth δ of the loaded layer in particle spacings h_p.
pub const LAYER_DEPTH_IN_SPACINGS: f64 = 1.0;
/// Sample angles per arc piece (the arc between two lattice lines) in the layer integrals.
pub const SAMPLES_PER_PIECE: usize = 8;
/// Sample radii per particle spacing of the layer's depth.
pub const SAMPLES_PER_SPACING: usize = 32;

/// One pressure load on one material, with its layer particles resolved at setup.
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
    /// Depth δ of the loaded layer (m).
    pub depth: f64,
    /// Indices of the layer particles (those whose region meets the layer).
    pub particles: Vec<usize>,
    /// Π_p = ∫_{Ω_p∩Λ} p dA / P (m³ with the slab thickness), same order.
    pub pressure_volume: Vec<f64>,
    /// B_p = ∫_{Ω_p∩Λ} −∇p dA / P (m², reference configuration), same order.
    pub body_force: Vec<DVec3>,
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

/// The owner of a point: the particle of its sub-cell of the lattice (spacing `h`), else the
/// particle nearest to it, among the `candidates` (indices into `x0`).
struct SubCellOwners<'a> {
    x0: &'a [DVec3],
    lower: DVec3,
    h: DVec3,
    candidates: Vec<usize>,
    by_sub_cell: BTreeMap<[i64; 2], Vec<usize>>,
}

impl<'a> SubCellOwners<'a> {
    fn new(x0: &'a [DVec3], lower: DVec3, h: DVec3, candidates: Vec<usize>) -> Self {
        let mut by_sub_cell: BTreeMap<[i64; 2], Vec<usize>> = BTreeMap::new();
        for &i in &candidates {
            let key = sub_cell(x0[i], lower, h);
            by_sub_cell.entry(key).or_default().push(i);
        }
        Self {
            x0,
            lower,
            h,
            candidates,
            by_sub_cell,
        }
    }

    fn owner(&self, q: DVec3) -> Option<usize> {
        let distance = |i: &&usize| (self.x0[**i].truncate() - q.truncate()).length();
        let nearest = |set: &[usize]| {
            set.iter()
                .min_by(|a, b| distance(a).total_cmp(&distance(b)))
                .copied()
        };
        match self.by_sub_cell.get(&sub_cell(q, self.lower, self.h)) {
            Some(own) => nearest(own),
            None => nearest(&self.candidates),
        }
    }
}

/// The sub-cell (spacing `h` from `lower`) holding `x`, in x–y.
fn sub_cell(x: DVec3, lower: DVec3, h: DVec3) -> [i64; 2] {
    [0, 1].map(|d| ((x[d] - lower[d]) / h[d]).floor() as i64)
}

/// The exact radial integrals of the profile over s0 ≤ s ≤ s1 (ρ = R + sδ, dA = ρ dθ δ ds):
/// [∫ p/P ρ δ ds, ∫ |∇p|/P ρ δ ds] with p/P = (1 − s)² and |∇p|/P = 2(1 − s)/δ, so that the
/// samples' sums are the layer's integrals to round-off, whatever the sampling.
fn profile_integrals(r: f64, depth: f64, s0: f64, s1: f64) -> [f64; 2] {
    // (1 − s)² (R + δ s) = R + (δ − 2R) s + (R − 2δ) s² + δ s³
    let p = |s: f64| {
        s * (r + s * ((depth - 2.0 * r) / 2.0 + s * ((r - 2.0 * depth) / 3.0 + s * depth / 4.0)))
    };
    // 2 (1 − s)(R + δ s)/δ = (2/δ)(R + (δ − R) s − δ s²)
    let b = |s: f64| 2.0 / depth * s * (r + s * ((depth - r) / 2.0 - s * depth / 3.0));
    [depth * (p(s1) - p(s0)), depth * (b(s1) - b(s0))]
}

/// Resolve the layer particles of one load and their integrals Π_p, B_p (module doc): the
/// layer Λ of depth δ = h_p behind the loaded arcs, sampled on a polar grid whose angles cut
/// at the sub-cell lattice (spacing `h`), each sample given to the particle of its sub-cell,
/// else to the nearest one.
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
    let spacing = h.x.min(h.y);
    let depth = LAYER_DEPTH_IN_SPACINGS * spacing;
    // the particles outside the disk within reach of the layer can own a sample
    let reach = depth + 2.0 * h.x.max(h.y);
    let radial = |i: usize| (DVec3::new(p.x0[i].x, p.x0[i].y, 0.0) - c).length();
    let near: Vec<usize> = (0..p.len())
        .filter(|&i| (r..r + reach).contains(&radial(i)))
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
    let owners = SubCellOwners::new(&p.x0, grid.lower, h, near);
    let arcs = arcs_inside(c, r, grid.lower, grid.upper()).unwrap_or_else(|| vec![[0.0, TAU]]);
    let mut pressure_volume: BTreeMap<usize, f64> = BTreeMap::new();
    let mut body_force: BTreeMap<usize, DVec3> = BTreeMap::new();
    let radii = (LAYER_DEPTH_IN_SPACINGS * SAMPLES_PER_SPACING as f64).ceil() as usize;
    let ds = 1.0 / radii as f64;
    let thickness = grid.dx.z;
    for arc in arcs {
        for piece in lattice_crossings(c, r, grid.lower, h, arc).windows(2) {
            let dtheta = (piece[1] - piece[0]) / SAMPLES_PER_PIECE as f64;
            for a in 0..SAMPLES_PER_PIECE {
                let (t0, t1) = (
                    piece[0] + a as f64 * dtheta,
                    piece[0] + (a + 1) as f64 * dtheta,
                );
                let theta = 0.5 * (t0 + t1);
                let r_hat = DVec3::new(theta.cos(), theta.sin(), 0.0);
                // ∫ r̂ dθ over the sample's angles
                let r_hat_integral = DVec3::new(t1.sin() - t0.sin(), t0.cos() - t1.cos(), 0.0);
                for b in 0..radii {
                    let (s0, s1) = (b as f64 * ds, (b + 1) as f64 * ds);
                    let rho = r + 0.5 * (s0 + s1) * depth;
                    let Some(i) = owners.owner(c + rho * r_hat) else {
                        continue;
                    };
                    let [p_integral, b_integral] = profile_integrals(r, depth, s0, s1);
                    *pressure_volume.entry(i).or_default() += p_integral * dtheta * thickness;
                    *body_force.entry(i).or_default() += (b_integral * thickness) * r_hat_integral;
                }
            }
        }
    }
    if pressure_volume.is_empty() {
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
        depth,
        particles: pressure_volume.keys().copied().collect(),
        pressure_volume: pressure_volume.values().copied().collect(),
        body_force: body_force.values().copied().collect(),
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

/// The surface-pressure system for `D` active axes and stencil width `N`: f_ext,i = Σ_p P(t)
/// (S_ip B_p − J_p Π_p ∇S_ip), a_i += f_ext,i/m_i, v*_i += Δt f_ext,i/m_i, then the velocity
/// BCs on v*.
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
        for load in loads.iter_mut() {
            load.applied = load.pressure_at(clock.time);
            for_each_layer_force::<D, N>(load, p, geom, |n, f| {
                nodes.f_ext[n] += f;
                touched.push(n);
            });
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

/// Visit the nodal forces of one load's layer particles at its applied pressure:
/// `f(node, P (S_ip B_p − J_p Π_p ∇S_ip))`.
fn for_each_layer_force<const D: usize, const N: usize>(
    load: &PressureLoad,
    p: &Particles,
    geom: &super::shape::ShapeGeom,
    mut f: impl FnMut(usize, DVec3),
) {
    let strides = geom.strides;
    let pressure = load.applied;
    let layer = load
        .particles
        .iter()
        .zip(&load.pressure_volume)
        .zip(&load.body_force);
    for ((&i, &pi), &b) in layer {
        let body = pressure * b;
        // P Π_p on the current volume: J_p = V_p/V_p⁰
        let pressure_volume = pressure * pi * (p.vol[i] / p.vol0[i]);
        let st = Stencil::<N>::new::<D>(p.x[i], geom);
        let origin = st.base[0] * strides[0] + st.base[1] * strides[1] + st.base[2] * strides[2];
        st.for_each::<D>(strides, |off, w, grad| {
            f(origin + off, w * body - pressure_volume * grad);
        });
    }
}

/// The work of the loads in this step, Σ_i f_ext,i·Δt v*_i (for the energy budget,
/// `mpm::sanity`): the nodal displacement Δt v*_i is what the particle update moves the
/// particles by, Δx_p = Δt Σ_i S_ip v*_i.
fn load_work<const D: usize, const N: usize>(
    loads: &[PressureLoad],
    p: &Particles,
    nodes: &NodeFields,
    geom: &super::shape::ShapeGeom,
    dt: f64,
) -> f64 {
    let mut work = 0.0;
    for load in loads {
        for_each_layer_force::<D, N>(load, p, geom, |n, f| {
            work += dt * f.dot(nodes.vel_new[n]);
        });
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
