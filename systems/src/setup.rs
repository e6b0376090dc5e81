//! From a [`Scene`] to a runnable [`Simulation`]: grid and resources, one entity per material
//! (particles seeded on a lattice for solids, cell fields for fluids), and a schedule holding
//! only the systems of the scene's effects.

use crate::eos::SolidEos;
use crate::models::ModelRegistry;
use crate::mpm::ForcePath;
use bevy_ecs::prelude::{Entity, With};
use glam::DVec3;
use mpmice_engine::components::{Material, ParticleLayout, Particles, Phase};
use mpmice_engine::effects::Effect;
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::grid::Grid;
use mpmice_engine::resources::{
    Boundaries, GridRes, Physics, RunStatus, SimClock, TimeStepControl,
};
use mpmice_engine::scene::{Scene, Shape};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
use mpmice_engine::sim::Simulation;

/// Build a simulation with the built-in models.
pub fn build(scene: &Scene, threads: usize) -> Result<Simulation, SceneErrors> {
    build_with(scene, &ModelRegistry::default(), threads)
}

/// Build the world and schedule only (for `mpmice schedule` and tests).
pub fn build_builder(scene: &Scene, models: &ModelRegistry) -> Result<SimBuilder, SceneErrors> {
    build_builder_on(scene, models, ForcePath::for_scene(scene))
}

/// [`build_builder`] with the MPM internal-force path chosen by the caller (tests compare the
/// two paths).
pub fn build_builder_on(
    scene: &Scene,
    models: &ModelRegistry,
    force_path: ForcePath,
) -> Result<SimBuilder, SceneErrors> {
    build_builder_ranked(scene, models, force_path, None)
}

/// One rank of a distributed run of `scene` (see [`mpmice_engine::dist`]): the world of the
/// rank's block, with the exchange systems of its rank faces and the reductions that give
/// every rank the 1-rank time step and failure.
pub fn build_rank(
    scene: &Scene,
    models: &ModelRegistry,
    rank: mpmice_engine::dist::Rank,
    threads: usize,
) -> Result<Simulation, SceneErrors> {
    distributable(scene, &rank.decomposition)?;
    let block = rank.decomposition.block(rank.comm.rank());
    let local = scene.on_block(block);
    let comm = rank.comm.clone();
    let built = build_builder_ranked(&local, models, ForcePath::for_scene(scene), Some(rank));
    // a cell the set-up refuses lies in one block: every rank learns it before the first
    // exchange, so none waits for a rank that stopped
    let mine = match &built {
        Ok(_) => Vec::new(),
        Err(e) => {
            e.0.iter()
                .flat_map(|f| [f.field.as_str(), f.message.as_str()])
                .collect::<Vec<_>>()
                .join("\0")
                .into_bytes()
        }
    };
    let all = comm.all_gather(&mine);
    if let Some((r, bytes)) = all.iter().enumerate().find(|(_, b)| !b.is_empty()) {
        let text = String::from_utf8_lossy(bytes);
        let parts: Vec<&str> = text.split('\0').collect();
        let errors = parts
            .chunks(2)
            .map(|p| SceneError::new(p[0], format!("(rank {r}) {}", p.get(1).unwrap_or(&""))))
            .collect();
        return Err(SceneErrors(errors));
    }
    let (mut world, schedule, listing) = built?.build();
    crate::ice::halo::exchange_initial(&mut world);
    Ok(Simulation::new(world, schedule, listing, threads))
}

/// The world and schedule of rank 0 of `scene` on `decomposition` (for `mpmice schedule`;
/// nothing is exchanged).
pub fn rank_builder(
    scene: &Scene,
    models: &ModelRegistry,
    decomposition: mpmice_engine::dist::Decomposition,
) -> Result<SimBuilder, SceneErrors> {
    distributable(scene, &decomposition)?;
    let comm = mpmice_engine::dist::ThreadComm::world(decomposition.size()).swap_remove(0);
    let rank = mpmice_engine::dist::Rank::new(std::sync::Arc::new(comm), decomposition);
    let block = rank.decomposition.block(0);
    build_builder_ranked(
        &scene.on_block(block),
        models,
        ForcePath::for_scene(scene),
        Some(rank),
    )
}

/// What a distributed run supports today: fluid-only scenes (MPM and the coupling on ranks
/// are not implemented yet), and no cut along the gravity axis of a single fluid in
/// hydrostatic balance (its set-up marches each whole column).
pub fn distributable(
    scene: &Scene,
    decomposition: &mpmice_engine::dist::Decomposition,
) -> Result<(), SceneErrors> {
    let fail = |field: &str, msg: String| Err(SceneErrors(vec![SceneError::new(field, msg)]));
    if decomposition.size() == 1 {
        return Ok(());
    }
    if let Some(m) = scene.materials.iter().find(|m| m.model.is_some()) {
        return fail(
            "materials",
            format!(
                "solid material `{}`: runs on several ranks support fluid-only (ICE) scenes so far; run solids and coupled scenes on one rank",
                m.name
            ),
        );
    }
    let n_fluids = scene.materials.iter().filter(|m| m.eos.is_some()).count();
    if scene.effects.contains(&Effect::Gravity) && n_fluids == 1 {
        for d in 0..3 {
            if scene.gravity[d] != 0.0 && decomposition.ranks[d] > 1 {
                return fail(
                    "ranks",
                    format!(
                        "a single fluid under gravity along {} starts in hydrostatic balance over whole columns: do not cut that axis (ranks along it must be 1, got {})",
                        ["x", "y", "z"][d],
                        decomposition.ranks[d]
                    ),
                );
            }
        }
    }
    Ok(())
}

fn build_builder_ranked(
    scene: &Scene,
    models: &ModelRegistry,
    force_path: ForcePath,
    rank: Option<mpmice_engine::dist::Rank>,
) -> Result<SimBuilder, SceneErrors> {
    models.validate(scene)?;
    let coupled = crate::coupling::is_coupled(scene);
    let grid = scene.grid();
    let effects = scene.effect_set();
    let mut b = SimBuilder::new(effects.clone());
    let ranked = rank.is_some();
    if let Some(rank) = rank {
        b.world.insert_resource(rank);
    }
    let gravity = if effects.has(Effect::Gravity) {
        DVec3::from_array(scene.gravity)
    } else {
        DVec3::ZERO
    };
    let damping = if effects.has(Effect::ArtificialDamping) {
        scene.damping
    } else {
        0.0
    };
    b.world.insert_resource(GridRes(grid.clone()));
    b.world.insert_resource(SimClock {
        time: 0.0,
        dt: 0.0,
        step: 0,
        end_time: scene.end_time,
    });
    b.world.insert_resource(TimeStepControl {
        cfl: scene.cfl,
        fixed: scene.effective_fixed_dt(),
        max: scene.max_dt.unwrap_or(f64::INFINITY),
        all_axes: scene.cfl_all_axes,
        proposal: f64::INFINITY,
        limited_by: String::new(),
    });
    b.world.insert_resource(Physics {
        gravity,
        damping,
        reference_pressure: scene.reference_pressure,
    });
    b.world
        .insert_resource(Boundaries(scene.domain.boundaries.as_array()));
    b.world.init_resource::<RunStatus>();
    crate::coupling::ensure_shared_cells(&mut b.world, &grid, scene.reference_pressure);
    b.add(
        Step::TimeStep,
        Part::Setup,
        crate::core::reset_time_step_proposal,
    );

    let mut errors = Vec::new();
    let mut installers = Vec::new();
    for (i, spec) in scene.materials.iter().enumerate() {
        let phase = if spec.model.is_some() {
            Phase::Solid
        } else {
            Phase::Fluid
        };
        let material = Material {
            index: i,
            name: spec.name.clone(),
            phase,
            density: spec.density,
            specific_heat: spec.specific_heat,
        };
        let entity = b.world.spawn(material).id();
        match phase {
            Phase::Solid => match spawn_solid(&mut b, scene, i, &grid, models, entity) {
                Ok(install) => installers.push((install, entity)),
                Err(e) => errors.push(e),
            },
            Phase::Fluid => match models.fluid_eos(i, spec) {
                Ok(eos) => {
                    if let Err(mut e) =
                        crate::ice::spawn_fluid(&mut b, scene, i, &grid, entity, eos)
                    {
                        errors.append(&mut e.0);
                    }
                }
                Err(e) => errors.push(e),
            },
        }
    }
    if !errors.is_empty() {
        return Err(SceneErrors(errors));
    }
    if coupled {
        // solids join the common grid: their cell fields from their particles, then Σθ = 1
        let bcs = scene.domain.boundaries.as_array();
        let mut q = b
            .world
            .query_filtered::<Entity, (With<Particles>, With<SolidEos>)>();
        let solids: Vec<Entity> = q.iter(&b.world).collect();
        for e in solids {
            crate::coupling::spawn_solid_cells(&mut b.world, &grid, &bcs, e);
        }
        crate::ice::check_volume_fractions(&mut b.world, scene, &grid)?;
    }
    if effects.has(Effect::SolidMechanics) {
        crate::mpm::schedule(&mut b, scene, force_path)?;
        if effects.has(Effect::SurfacePressure) {
            crate::mpm::surface_pressure::schedule(&mut b, scene, force_path)?;
        }
    }
    // The constitutive models join step 13 after the particle update (update stress last).
    for (install, entity) in installers {
        install(&mut b, entity);
    }
    if effects.has(Effect::FluidFlow) {
        crate::ice::schedule(&mut b, scene);
    }
    if coupled {
        crate::coupling::schedule(&mut b, scene);
    }
    if ranked {
        b.add(Step::TimeStep, Part::Finish, crate::core::reduce_time_step);
    }
    b.add(Step::TimeStep, Part::Finish, crate::core::choose_time_step);
    if ranked {
        b.add(Step::Diagnostics, Part::Finish, crate::core::reduce_failure);
    }
    b.add(Step::Diagnostics, Part::Finish, crate::core::advance_clock);
    Ok(b)
}

/// Build a simulation with a given model registry and thread count (0 = all cores).
pub fn build_with(
    scene: &Scene,
    models: &ModelRegistry,
    threads: usize,
) -> Result<Simulation, SceneErrors> {
    let b = build_builder(scene, models)?;
    let (world, schedule, listing) = b.build();
    Ok(Simulation::new(world, schedule, listing, threads))
}

/// Seed particles of solid material `i`; returns the installer of its constitutive model.
fn spawn_solid(
    b: &mut SimBuilder,
    scene: &Scene,
    i: usize,
    grid: &Grid,
    models: &ModelRegistry,
    entity: bevy_ecs::entity::Entity,
) -> Result<crate::models::ModelInstaller, SceneError> {
    let spec = &scene.materials[i];
    let installed = models.solid_model(i, spec)?;
    let particles = seed_particles(scene, i, grid)?;
    let ppc = spec.particles_per_cell as f64;
    let mut half_width = DVec3::ZERO;
    for d in 0..grid.dim {
        half_width[d] = 0.5 * grid.dx[d] / ppc;
    }
    let layout = ParticleLayout {
        half_width,
        store_vel_grad: installed.needs_velocity_gradient,
    };
    b.world
        .entity_mut(entity)
        .insert((particles, layout, installed.eos));
    if installed.pointwise {
        b.world
            .entity_mut(entity)
            .insert(crate::mpm::StressInParticleUpdate);
    }
    Ok(installed.install)
}

/// Particles on a regular lattice of `particles_per_cell`^dim points per cell, kept where a
/// region of the material contains them (the first such region sets their initial state). A
/// region's `volume_fraction` θ_r is the share of the lattice volume its particles fill,
/// V_p = θ_r V/ppc^D (1: a dense solid; below 1 a dilute solid mixed with fluids in every
/// cell, as in the uniform exchange boxes). With `fill = "clipped"` a sub-cell that a region
/// boundary cuts gets the volume of its overlap with the regions, at the overlap's centroid
/// ([`crate::seeding`]).
pub fn seed_particles(scene: &Scene, i: usize, grid: &Grid) -> Result<Particles, SceneError> {
    let spec = &scene.materials[i];
    let dim = grid.dim;
    let upper = grid.upper();
    for (j, r) in spec.regions.iter().enumerate() {
        let (lo, hi) = match &r.shape {
            Shape::Box { lower, upper } => (DVec3::from_array(*lower), DVec3::from_array(*upper)),
            Shape::Sphere { center, radius } => (
                DVec3::from_array(*center) - DVec3::splat(*radius),
                DVec3::from_array(*center) + DVec3::splat(*radius),
            ),
            Shape::Annulus {
                center,
                outer_radius,
                ..
            } => (
                DVec3::from_array(*center) - DVec3::splat(*outer_radius),
                DVec3::from_array(*center) + DVec3::splat(*outer_radius),
            ),
            Shape::Everywhere => (grid.lower, upper),
        };
        let faces = scene.domain.boundaries.as_array();
        for d in 0..dim {
            let tol = 1e-12 * (upper[d] - grid.lower[d]);
            // A symmetry face stands for the mirror image beyond it: a region symmetric about
            // that plane (its bounding box centred on it, e.g. the quarter of an annulus
            // centred on the corner) may extend past it; the lattice seeds only inside the
            // grid, and the part cut off is the mirror image of the part kept.
            let mirrored = |slot: usize, plane: f64| {
                faces[slot] == mpmice_engine::scene::FaceBc::Symmetry
                    && (0.5 * (lo[d] + hi[d]) - plane).abs() <= tol
            };
            if (lo[d] < grid.lower[d] - tol && !mirrored(2 * d, grid.lower[d]))
                || (hi[d] > upper[d] + tol && !mirrored(2 * d + 1, upper[d]))
            {
                return Err(SceneError::new(
                    format!("materials[{i}].regions[{j}].shape"),
                    format!(
                        "extends outside the domain on axis {d}: [{}, {}] not within [{}, {}]; particles must lie inside the grid (only a symmetry face may cut a body)",
                        lo[d], hi[d], grid.lower[d], upper[d]
                    ),
                ));
            }
        }
    }
    for (j, r) in spec.regions.iter().enumerate() {
        if r.volume_fraction.is_nan() || r.volume_fraction <= 0.0 {
            return Err(SceneError::new(
                format!("materials[{i}].regions[{j}].volume_fraction"),
                format!(
                    "a solid region's volume fraction (the share of its particle lattice the solid fills) must be in (0, 1], got {}",
                    r.volume_fraction
                ),
            ));
        }
    }
    let n = spec.particles_per_cell;
    let per_cell = n.pow(dim as u32);
    let vol = grid.cell_volume() / per_cell as f64;
    let mut p = Particles::default();
    let cells = grid.cells;
    let mut half = DVec3::ZERO;
    for d in 0..dim {
        half[d] = 0.5 * grid.dx[d] / n as f64;
    }
    for k in 0..cells[2] {
        for jj in 0..cells[1] {
            for ii in 0..cells[0] {
                let ijk = [ii, jj, k];
                for sub in 0..per_cell {
                    let mut x = DVec3::ZERO;
                    let mut s = sub;
                    for d in 0..3 {
                        if d < dim {
                            let a = s % n;
                            s /= n;
                            x[d] = grid.lower[d]
                                + (ijk[d] as f64 + (a as f64 + 0.5) / n as f64) * grid.dx[d];
                        } else {
                            x[d] = grid.lower[d] + 0.5 * grid.dx[d];
                        }
                    }
                    if let Some(f) =
                        crate::seeding::sub_cell_fill(&spec.regions, x, half, dim, spec.fill)
                    {
                        let r = &spec.regions[f.region];
                        let x = f.position;
                        let mut v = DVec3::from_array(r.velocity);
                        if let Some(prof) = &r.velocity_profile {
                            v += prof.at(x);
                        }
                        // a dilute solid (θ_r < 1) fills θ_r of its lattice volume; a cut
                        // sub-cell (clipped rule) its sampled share
                        let vp = f.share * vol;
                        p.push(x, v, spec.density * vp, vp, r.temperature);
                    }
                }
            }
        }
    }
    if p.is_empty() {
        return Err(SceneError::new(
            format!("materials[{i}].regions"),
            "no particle lies inside the regions at this resolution",
        ));
    }
    Ok(p)
}

/// How far above the stable step a scene's `fixed_dt` may be: a Courant number Δt/Δt_stable
/// (Δt_stable: the CFL step at CFL 1) up to this is left to run (and to fail with a
/// diagnosis if it is unstable); above it the scene is refused.
pub const MAX_FIXED_DT_COURANT: f64 = 2.0;

/// The stable time step of `scene` at its initial state, at CFL 1 (s), and what limits it:
/// the proposals of step 0 (the solids' wave speeds, the fluids' acoustic CFL, viscosity)
/// of a copy of the scene built without `fixed_dt` or `max_dt`. `None` if no physics
/// proposes a finite step.
pub fn stable_time_step(scene: &Scene, models: &ModelRegistry) -> Option<(f64, String)> {
    let mut probe = scene.clone();
    probe.fixed_dt = None;
    probe.fixed_dt_resolution = None;
    probe.max_dt = None;
    let mut sim = build_with(&probe, models, 1).ok()?;
    // the proposals are made at the start of the step; its outcome does not matter
    let _ = sim.step();
    let ctl = sim.world.resource::<TimeStepControl>();
    let stable = ctl.proposal / ctl.cfl;
    (stable.is_finite() && stable > 0.0).then(|| (stable, ctl.limited_by.clone()))
}

/// Refuse a `fixed_dt` more than [`MAX_FIXED_DT_COURANT`] times the scene's stable step
/// ([`stable_time_step`]): such a run cannot be stable, and a run that happens not to blow
/// up within its steps would report garbage as "ok".
pub fn check_fixed_time_step(scene: &Scene, models: &ModelRegistry) -> Result<(), SceneError> {
    let Some(dt) = scene.effective_fixed_dt() else {
        return Ok(());
    };
    let Some((stable, limited_by)) = stable_time_step(scene, models) else {
        return Ok(());
    };
    let limit = MAX_FIXED_DT_COURANT * stable;
    if dt > limit {
        let field = if scene.fixed_dt_resolution.is_some() {
            "fixed_dt (scaled by fixed_dt_resolution / resolution)"
        } else {
            "fixed_dt"
        };
        return Err(SceneError::new(
            field,
            format!(
                "must be ≤ {limit:.3e} s ({MAX_FIXED_DT_COURANT} × the stable step {stable:.3e} s at CFL 1, limited by {limited_by}), got {dt:.3e} s ({:.1} × the stable step)",
                dt / stable
            ),
        ));
    }
    Ok(())
}
