//! Constitutive models of solids (paper step 7) and how a model plugs into the engine.

// Range checks are written `!(x > 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
//!
//! A model is a component on the material entity (its parameters and any per-particle history
//! it keeps) plus one system that updates the Cauchy stress of that material's particles. The
//! system runs in [`Step::AdvectSolids`], right after the particle update (update stress
//! last, as the reference does: see `mpmice_engine::schedule`), and once at setup for σ(F⁰).
//! Implement [`ConstitutiveModel`] and register it by name with [`ModelRegistry::register`]
//! (one file, the model, plus one registration); a scene then selects it with
//! `model = { type = "<name>", ... }` or `model = { type = "custom", name = "<name>",
//! params = { ... } }`. The model's factory parses and checks its own parameters (the
//! built-in ones in [`linear_elastic`] and [`neo_hookean`]). Nothing in `engine` or
//! `systems` has to change (the test `tests/custom_model.rs` does exactly this). The same
//! registry holds the fluid EOSs ([`ModelRegistry::register_fluid_eos`]).
//!
//! A model must also answer the two questions the fluid–structure coupling asks in the
//! equilibrium-pressure step (paper step 2): the pressure and dp/dρ at a given density, and the
//! density at a given pressure. It answers them through a [`SolidEos`] (in [`crate::eos`]).

use crate::eos::{FluidEos, FluidEosLaw, SolidEos, ideal_gas, stiffened_gas};
use crate::law_params::ParamError;
use crate::pointwise_stress::{PointState, PointwiseStress};
use bevy_ecs::component::Mutable;
use bevy_ecs::prelude::*;
use glam::DMat3;
use mpmice_engine::components::Particles;
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::io::checkpoint::ModelStateHook;
use mpmice_engine::resources::{SimClock, TimeStepControl};
use mpmice_engine::scene::{LawSpec, MaterialSpec, Scene};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

pub mod linear_elastic;
pub mod neo_hookean;

pub use linear_elastic::LinearElastic;
pub use neo_hookean::NeoHookean;

/// A constitutive model of a solid material.
pub trait ConstitutiveModel: Component<Mutability = Mutable> + Send + Sync + 'static {
    /// Update σ_p of every particle of the material (USL: from the deformation gradient F_p
    /// the particle update just produced, and L_p if
    /// [`ConstitutiveModel::needs_velocity_gradient`]). `dt` is the step that produced F_p
    /// (0 in the initial evaluation at setup).
    fn update_stress(&mut self, particles: &mut Particles, dt: f64);

    /// Dilatational wave speed √((K + 4G/3)/ρ) (m/s) at micro-density ρ, for the stable
    /// time step Δt ≤ CFL·Δx/(c + |v|).
    fn wave_speed(&self, density: f64) -> f64;

    /// The volumetric equation of state used by the coupling (equilibrium pressure).
    fn eos(&self) -> SolidEos;

    /// Does the model need L_p stored on the particles?
    fn needs_velocity_gradient(&self) -> bool {
        false
    }

    /// Stored (strain) energy of the material's particles, Σ_p V_p⁰ ψ(F_p) (J); `None` if
    /// the model has no strain-energy function.
    fn strain_energy(&self, _particles: &Particles) -> Option<f64> {
        None
    }

    /// State the model keeps outside the particle columns (e.g. per-particle history in the
    /// component), as the bytes a checkpoint stores; `None` (the default) if it keeps none. A
    /// model with such state implements this and [`ConstitutiveModel::restore_state`], so
    /// that a restart continues bit for bit.
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }

    /// Put back the state [`ConstitutiveModel::save_state`] returned.
    fn restore_state(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err("the model keeps no state to restore".into())
    }
}

/// [`ConstitutiveModel::update_stress`] of a pointwise model: [`PointwiseStress::stress_at`]
/// at every particle (L_p is zero unless the model stores it).
pub fn update_stress_pointwise<M: PointwiseStress>(model: &M, p: &mut Particles, dt: f64) {
    let Particles {
        def_grad,
        vel_grad,
        stress,
        ..
    } = p;
    let stored_l = vel_grad.len() == def_grad.len();
    stress
        .par_iter_mut()
        .zip(def_grad.par_iter())
        .enumerate()
        .with_min_len(mpmice_engine::par::MIN_LEN)
        .for_each(|(i, (s, f))| {
            let l = if stored_l { vel_grad[i] } else { DMat3::ZERO };
            *s = model.stress_at(PointState {
                def_grad: f,
                vel_grad: &l,
                stress: s,
                dt,
            });
        });
}

/// How to ask a material's model for its strain energy without knowing its type.
#[derive(Component, Clone, Copy)]
pub struct StrainEnergyProbe(pub fn(&World, Entity) -> Option<f64>);

fn strain_energy_of<M: ConstitutiveModel>(world: &World, e: Entity) -> Option<f64> {
    let m = world.get::<M>(e)?;
    let p = world.get::<Particles>(e)?;
    m.strain_energy(p)
}

/// The checkpoint's access to the state of model `M` on a material entity.
fn model_state_hook<M: ConstitutiveModel>() -> ModelStateHook {
    ModelStateHook {
        save: |world, e| world.get::<M>(e)?.save_state(),
        restore: |world, e, bytes| match world.get_mut::<M>(e) {
            Some(mut m) => m.restore_state(bytes),
            None => Err("the material has no such model".into()),
        },
    }
}

/// Young's modulus E > 0 (finite) and Poisson's ratio ν in (−1, 0.5), as the elastic models
/// take them.
pub fn check_elastic_constants(youngs_modulus: f64, poisson_ratio: f64) -> Result<(), ParamError> {
    if !(youngs_modulus > 0.0 && youngs_modulus.is_finite()) {
        return Err(ParamError::new(
            "youngs_modulus",
            format!("must be > 0 Pa, got {youngs_modulus}"),
        ));
    }
    if !(poisson_ratio > -1.0 && poisson_ratio < 0.5) {
        return Err(ParamError::new(
            "poisson_ratio",
            format!("must be in (-1, 0.5), got {poisson_ratio}"),
        ));
    }
    Ok(())
}

/// Lamé parameters from Young's modulus and Poisson's ratio.
pub fn lame(youngs: f64, poisson: f64) -> (f64, f64) {
    let mu = youngs / (2.0 * (1.0 + poisson));
    let lambda = youngs * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson));
    (lambda, mu)
}

/// σ update system of model `M`, at the end of step 13 (and once at setup).
pub fn update_stress<M: ConstitutiveModel>(
    clock: Res<SimClock>,
    mut q: Query<(&mut M, &mut Particles)>,
) {
    for (mut model, mut particles) in &mut q {
        model.update_stress(&mut particles, clock.dt);
    }
}

/// Stable-time-step proposal of the materials using model `M`: min_p Δx_d/(c + |v_p,d|).
pub fn propose_time_step<M: ConstitutiveModel>(
    grid: Res<mpmice_engine::resources::GridRes>,
    mut ctl: ResMut<TimeStepControl>,
    q: Query<(&M, &Particles, &mpmice_engine::components::Material)>,
) {
    if ctl.fixed.is_some() {
        // A fixed step ignores proposals: do not pay for the velocity reductions.
        return;
    }
    let g = &grid.0;
    for (model, p, mat) in &q {
        let c = model.wave_speed(mat.density);
        let vmax = (0..g.dim)
            .map(|d| mpmice_engine::par::max_by(p.len(), |i| p.v[i][d].abs()))
            .collect::<Vec<_>>();
        let mut dt = f64::INFINITY;
        for (d, vm) in vmax.iter().enumerate() {
            dt = dt.min(g.dx[d] / (c + vm.max(0.0)));
        }
        let cfl = ctl.cfl;
        ctl.propose(cfl * dt, &format!("solid `{}` wave speed", mat.name));
    }
}

/// Builds a material law `T` from its material and parameter table, checking the parameters.
pub type LawFactory<T> =
    Arc<dyn Fn(&MaterialSpec, &toml::Table) -> Result<T, ParamError> + Send + Sync>;

/// Builds a model component from its material and parameter table.
pub type ModelFactory = LawFactory<InstalledModel>;

/// Builds a fluid's EOS from its material and parameter table.
pub type FluidEosFactory = LawFactory<FluidEos>;

/// Inserts a model component on a material entity and registers its systems (once).
pub type ModelInstaller = Box<dyn FnOnce(&mut SimBuilder, Entity)>;

/// What a factory returns: a closure that inserts the model on the material entity and
/// registers its systems, plus its equation of state.
pub struct InstalledModel {
    /// Inserts the model component on an entity and its systems in the schedule (once).
    pub install: ModelInstaller,
    /// The model's volumetric EOS.
    pub eos: SolidEos,
    /// Whether L_p must be stored.
    pub needs_velocity_gradient: bool,
    /// Whether the stress is evaluated inside the particle update ([`PointwiseStress`]).
    pub pointwise: bool,
}

/// Name → factory of every material law a scene can select: the constitutive models of
/// solids (`model = { type = ... }`) and the equations of state of fluids
/// (`eos = { type = ... }`). Each law parses and checks its own parameter table in its
/// factory; [`ModelRegistry::validate`] runs those checks for a whole scene.
#[derive(Clone)]
pub struct ModelRegistry {
    factories: BTreeMap<String, ModelFactory>,
    fluid_eos: BTreeMap<String, FluidEosFactory>,
}

impl Default for ModelRegistry {
    /// The registry with the built-in laws: the models `linear_elastic` and `neo_hookean`,
    /// the fluid EOSs `ideal_gas` and `stiffened_gas`.
    fn default() -> Self {
        let mut r = Self {
            factories: BTreeMap::new(),
            fluid_eos: BTreeMap::new(),
        };
        r.register_pointwise::<LinearElastic>(linear_elastic::NAME, LinearElastic::from_params);
        r.register_pointwise::<NeoHookean>(neo_hookean::NAME, NeoHookean::from_params);
        r.register_fluid_eos_factory(ideal_gas::NAME, Arc::new(ideal_gas::from_params));
        r.register_fluid_eos_factory(stiffened_gas::NAME, Arc::new(stiffened_gas::from_params));
        r
    }
}

impl ModelRegistry {
    /// Register model `M` under `name`. `make` builds it from the material and the scene's
    /// parameter table and checks the parameters; a [`ParamError`] is reported as an error
    /// of `materials[i].model.<parameter>` (or of `materials[i].model` as a whole; a
    /// `String` converts into that). Its stress system runs in step 13 after the particle
    /// update.
    pub fn register<M: ConstitutiveModel>(
        &mut self,
        name: &str,
        make: fn(&MaterialSpec, &toml::Table) -> Result<M, ParamError>,
    ) {
        self.register_with(name, make, false, |b| {
            b.add(Step::AdvectSolids, Part::Solid, update_stress::<M>)
        });
    }

    /// Register a pointwise model `M` under `name` (as [`ModelRegistry::register`]); its
    /// stress is evaluated inside the particle update of step 13.
    pub fn register_pointwise<M: ConstitutiveModel + PointwiseStress>(
        &mut self,
        name: &str,
        make: fn(&MaterialSpec, &toml::Table) -> Result<M, ParamError>,
    ) {
        self.register_with(name, make, true, crate::mpm::g2p::add_with_stress::<M>);
    }

    /// Register the fluid EOS `L` under `name`: `make` builds it from the material and the
    /// scene's parameter table and checks the parameters (errors as for
    /// [`ModelRegistry::register`], of `materials[i].eos`). A scene selects it with
    /// `eos = { type = "<name>", ... }`.
    pub fn register_fluid_eos<L: FluidEosLaw>(
        &mut self,
        name: &str,
        make: fn(&MaterialSpec, &toml::Table) -> Result<L, ParamError>,
    ) {
        self.register_fluid_eos_factory(
            name,
            Arc::new(move |m: &MaterialSpec, p: &toml::Table| {
                Ok(FluidEos::Custom(Arc::new(make(m, p)?)))
            }),
        );
    }

    fn register_fluid_eos_factory(&mut self, name: &str, factory: FluidEosFactory) {
        self.fluid_eos.insert(name.to_string(), factory);
    }

    fn register_with<M: ConstitutiveModel>(
        &mut self,
        name: &str,
        make: fn(&MaterialSpec, &toml::Table) -> Result<M, ParamError>,
        pointwise: bool,
        add_stress_update: fn(&mut SimBuilder),
    ) {
        let key = name.to_string();
        let factory: ModelFactory = Arc::new(move |spec: &MaterialSpec, params: &toml::Table| {
            let model = make(spec, params)?;
            let mut eos = model.eos();
            if eos.density0 <= 0.0 {
                eos.density0 = spec.density;
            }
            let needs_velocity_gradient = model.needs_velocity_gradient();
            Ok(InstalledModel {
                install: Box::new(move |b: &mut SimBuilder, e: Entity| {
                    b.world.entity_mut(e).insert((
                        model,
                        eos,
                        StrainEnergyProbe(strain_energy_of::<M>),
                        model_state_hook::<M>(),
                    ));
                    b.once(std::any::type_name::<M>(), |b| {
                        b.add(Step::TimeStep, Part::Solid, propose_time_step::<M>);
                        add_stress_update(b);
                        b.add_initial(update_stress::<M>);
                    });
                }),
                eos,
                needs_velocity_gradient,
                pointwise,
            })
        });
        self.factories.insert(key, factory);
    }

    /// The constitutive model of solid material `index` (`materials[index]`), built from its
    /// `model` spec; errors name the field.
    pub fn solid_model(
        &self,
        index: usize,
        material: &MaterialSpec,
    ) -> Result<InstalledModel, SceneError> {
        let Some(spec) = &material.model else {
            return Err(SceneError::new(
                format!("materials[{index}].model"),
                "a solid needs a `model`",
            ));
        };
        build_law(index, "model", "model", spec, &self.factories, material)
    }

    /// The EOS of fluid material `index` (`materials[index]`), built from its `eos` spec;
    /// errors name the field.
    pub fn fluid_eos(&self, index: usize, material: &MaterialSpec) -> Result<FluidEos, SceneError> {
        let Some(spec) = &material.eos else {
            return Err(SceneError::new(
                format!("materials[{index}].eos"),
                "a fluid needs an `eos`",
            ));
        };
        build_law(index, "eos", "EOS", spec, &self.fluid_eos, material)
    }

    /// [`Scene::validate`] and the parameter checks of every material's model and EOS, all
    /// problems at once.
    pub fn validate(&self, scene: &Scene) -> Result<(), SceneErrors> {
        let mut errors = match scene.validate() {
            Ok(()) => Vec::new(),
            Err(e) => e.0,
        };
        for (i, m) in scene.materials.iter().enumerate() {
            if m.model.is_some()
                && let Err(e) = self.solid_model(i, m)
            {
                errors.push(e);
            }
            if m.eos.is_some()
                && let Err(e) = self.fluid_eos(i, m)
            {
                errors.push(e);
            }
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(SceneErrors(errors))
        }
    }

    /// Registered model names.
    pub fn names(&self) -> Vec<String> {
        self.factories.keys().cloned().collect()
    }

    /// Registered fluid EOS names.
    pub fn fluid_eos_names(&self) -> Vec<String> {
        self.fluid_eos.keys().cloned().collect()
    }
}

/// Look up the law `spec` selects among `factories` and build it for `materials[index]`;
/// errors are of `materials[index].<key>[.<parameter>]`.
fn build_law<T>(
    index: usize,
    key: &str,
    what: &str,
    spec: &LawSpec,
    factories: &BTreeMap<String, LawFactory<T>>,
    material: &MaterialSpec,
) -> Result<T, SceneError> {
    let field = format!("materials[{index}].{key}");
    let selected = spec
        .selected()
        .map_err(|e| SceneError::new(format!("{field}.{}", e.field), e.message))?;
    let factory = factories.get(&selected.name).ok_or_else(|| {
        SceneError::new(
            field.clone(),
            format!(
                "unknown {what} `{}`; registered: {}",
                selected.name,
                factories.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        )
    })?;
    factory(material, &selected.params).map_err(|e| match e.parameter {
        Some(p) => SceneError::new(format!("{field}.{}{p}", selected.params_path), e.message),
        None => SceneError::new(field, e.message),
    })
}
