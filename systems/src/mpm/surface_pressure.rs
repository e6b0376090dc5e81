//! A ramped gauge pressure on a solid's surface (scene `[[loads]] type = "pressure"`, effect
//! `surface_pressure`): the traction t = −P(t) n on the body's surface r = R around a
//! pressurised disk |x − c| < R, applied as an external nodal force of the MPM momentum
//! equation, f_ext,i = Σ_p S_ip f_p, with a_i += f_ext,i/m_i and v*_i += Δt f_ext,i/m_i
//! (Eq. 8 with the external force the paper's Eq. 7 leaves out).
//!
//! # Method: a traction force per surface particle
//!
//! * **Surface particles.** The particles of the loaded material whose reference centre lies
//!   within one particle spacing h_p of the surface, R ≤ |X_p − c| < R + h_p (the
//!   outermost lattice layer on the body's side; h_p = Δx/particles per cell).
//! * **Force.** f_p = P(t) A_p r̂_p, r̂_p = (x_p − c)/|x_p − c|: the pressure pushes the body
//!   away from the cavity (the body's outward normal at the bore is −r̂, so t = −P(−r̂) = P r̂).
//!   The direction follows the particle; the area is the reference one (nominal traction,
//!   consistent with the small-strain Lamé solution the cylinder is checked against; the
//!   bore's area changes by u/R ≈ 3·10⁻⁴ there).
//! * **Area A_p: the arc nearest to the particle.** The loaded surface is the part of the
//!   circle inside the domain (a quarter for the symmetric cylinder). Each surface particle
//!   gets the arc of the points of that surface closer to it in angle than to any other
//!   surface particle: with the particles sorted by angle θ_k, the arc between the midpoints
//!   (θ_{k−1}+θ_k)/2 and (θ_k+θ_{k+1})/2, the first and last arcs reaching the ends of the
//!   surface; A_p = R·Δθ_k·(slab thickness). The shares add up to the whole surface, so
//!   Σ_p |f_p| = P·R·Θ·thickness exactly, and every stretch of the surface is carried by the
//!   particle nearest to it. Two cheaper choices were rejected after counting the lattice: the
//!   per-particle area V_p/h_p (the layer's particle count fluctuates with the lattice, so
//!   the total load is off by +12 % at 24 cells and +6 % at 48 on the quarter bore, a bias
//!   E_Σ would carry), and equal shares of the exact total (exact total, but the lattice
//!   aliasing makes the load per unit arc non-uniform in angle).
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

/// Arc shares Δθ_k of points at sorted angles `theta` on the interval [start, end]: the
/// boundaries are the midpoints between neighbours, the first and last shares reach the ends.
/// With `periodic`, the interval is the whole circle and the shares wrap around.
pub fn nearest_arc_shares(theta: &[f64], start: f64, end: f64, periodic: bool) -> Vec<f64> {
    let n = theta.len();
    let mid = |k: usize| 0.5 * (theta[k] + theta[k + 1]);
    (0..n)
        .map(|k| {
            let lo = if k > 0 {
                mid(k - 1)
            } else if periodic {
                0.5 * (theta[n - 1] - TAU + theta[0])
            } else {
                start
            };
            let hi = if k + 1 < n {
                mid(k)
            } else if periodic {
                0.5 * (theta[n - 1] + theta[0] + TAU)
            } else {
                end
            };
            hi - lo
        })
        .collect()
}

/// Resolve the surface particles and their areas of one load.
fn resolve(
    k: usize,
    spec: &LoadSpec,
    p: &Particles,
    spacing: f64,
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
    let flat = |x: DVec3| DVec3::new(x.x, x.y, 0.0) - c;
    let layer: Vec<(usize, f64)> = (0..p.len())
        .filter_map(|i| {
            let d = flat(p.x0[i]);
            let rho = d.length();
            (rho >= r && rho < r + spacing).then(|| (i, d.y.atan2(d.x).rem_euclid(TAU)))
        })
        .collect();
    let field = |key: &str| format!("loads[{k}].{key}");
    if layer.is_empty() {
        return Err(SceneError::new(
            field("radius"),
            format!(
                "no particle of the material lies in the surface layer {r} m ≤ |x − center| < {} m (the material must lie outside the pressurised disk, touching it)",
                r + spacing
            ),
        ));
    }
    let thickness = grid.dx.z;
    let mut particles = Vec::with_capacity(layer.len());
    let mut area = Vec::with_capacity(layer.len());
    let arcs = arcs_inside(c, r, grid.lower, grid.upper());
    match arcs {
        None => {
            let mut sorted = layer.clone();
            sorted.sort_by(|a, b| a.1.total_cmp(&b.1));
            let theta: Vec<f64> = sorted.iter().map(|s| s.1).collect();
            let shares = nearest_arc_shares(&theta, 0.0, TAU, true);
            for ((i, _), d) in sorted.iter().zip(shares) {
                particles.push(*i);
                area.push(r * d * thickness);
            }
        }
        Some(arcs) => {
            let mut assigned = vec![false; layer.len()];
            for [a, b] in arcs {
                let mut on: Vec<(usize, f64)> = Vec::new();
                for (j, (i, th)) in layer.iter().enumerate() {
                    let t = a + (th - a).rem_euclid(TAU);
                    if !assigned[j] && t <= b + 1e-12 {
                        assigned[j] = true;
                        on.push((*i, t));
                    }
                }
                if on.is_empty() {
                    continue;
                }
                on.sort_by(|x, y| x.1.total_cmp(&y.1));
                let theta: Vec<f64> = on.iter().map(|s| s.1).collect();
                let shares = nearest_arc_shares(&theta, a, b, false);
                for ((i, _), d) in on.iter().zip(shares) {
                    particles.push(*i);
                    area.push(r * d * thickness);
                }
            }
            if let Some(j) = assigned.iter().position(|a| !a) {
                return Err(SceneError::new(
                    field("center"),
                    format!(
                        "surface particle at {:?} faces a part of the circle outside the domain; the loaded circle must lie in the domain where the body touches it",
                        p.x0[layer[j].0].to_array()
                    ),
                ));
            }
        }
    }
    Ok(PressureLoad {
        center: c,
        radius: r,
        pressure: *pressure,
        ramp_time: *ramp_time,
        ramp: *ramp,
        particles,
        area,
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
        // Particle spacing h_p = 2 × half-width (the larger one if x and y differ).
        let spacing = 2.0 * layout.half_width.x.max(layout.half_width.y);
        match resolve(k, spec, p, spacing, &grid) {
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
            for (&i, &a) in load.particles.iter().zip(&load.area) {
                let x = p.x[i];
                let radial = DVec3::new(x.x - load.center.x, x.y - load.center.y, 0.0);
                let f = (pressure * a) * radial.normalize_or_zero();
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
        for (&i, &a) in load.particles.iter().zip(&load.area) {
            let x = p.x[i];
            let radial = DVec3::new(x.x - load.center.x, x.y - load.center.y, 0.0);
            let f = (load.applied * a) * radial.normalize_or_zero();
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

    #[test]
    fn nearest_arc_shares_cover_the_interval() {
        let theta = [0.1, 0.15, 0.4, 1.0, 1.2];
        let s = nearest_arc_shares(&theta, 0.0, 1.5, false);
        // Boundaries 0, 0.125, 0.275, 0.7, 1.1, 1.5.
        let expect = [0.125, 0.15, 0.425, 0.4, 0.4];
        for (a, b) in s.iter().zip(expect) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
        let w = nearest_arc_shares(&theta, 0.0, TAU, true);
        assert!((w.iter().sum::<f64>() - TAU).abs() < 1e-14);
        assert!((w[0] - (0.125 - 0.5 * (1.2 - TAU + 0.1))).abs() < 1e-15);
    }
}
