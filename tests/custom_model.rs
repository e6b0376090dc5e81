//! A constitutive model defined outside the engine (here: a Kelvin–Voigt viscoelastic solid,
//! σ = σ_elastic(F) + η·2·sym(L)), registered through `ModelRegistry::register` and selected
//! by a scene with `model = { type = "custom", name = "...", params = {...} }`. Nothing in
//! `engine` or `systems` knows about it.
//!
//! Check that it is used: its stress system is in the schedule, and its damping reduces the
//! vibrating bar's kinetic energy after one period by the modal decay factor. For
//! ρü = E u'' + 2η u̇'' (1D: σ = Eε + 2ηε̇) the mode sin(βX) decays as exp(−ηβ²t/ρ) in
//! amplitude, so the kinetic energy at t = T (all energy kinetic) is the elastic run's times
//! exp(−2ηβ²T/ρ). η is kept small enough for the explicit viscous limit Δt < ρΔx²/(4η).

mod mpm_common;

use bevy_ecs::prelude::*;
use mpmice_engine::components::Particles;
use mpmice_engine::scene::Scene;
use mpmice_scenarios::scenes::mpm::vibrating_bar;
use mpmice_systems::eos::SolidEos;
use mpmice_systems::models::{ConstitutiveModel, LinearElastic, ModelRegistry};

/// Kelvin–Voigt solid: small-strain elasticity plus a viscous stress 2η sym(L).
#[derive(Component)]
struct KelvinVoigt {
    elastic: LinearElastic,
    /// Viscosity η (Pa·s).
    eta: f64,
}

impl ConstitutiveModel for KelvinVoigt {
    fn update_stress(&mut self, p: &mut Particles, _dt: f64) {
        for i in 0..p.len() {
            let l = p.vel_grad[i];
            p.stress[i] = self.elastic.stress(&p.def_grad[i]) + (l + l.transpose()) * self.eta;
        }
    }

    fn wave_speed(&self, density: f64) -> f64 {
        self.elastic.wave_speed(density)
    }

    fn eos(&self) -> SolidEos {
        self.elastic.eos()
    }

    fn needs_velocity_gradient(&self) -> bool {
        true
    }
}

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::default();
    r.register::<KelvinVoigt>("kelvin_voigt", |_, params| {
        let get = |k: &str| {
            params
                .get(k)
                .and_then(|v| v.as_float())
                .ok_or(format!("params.{k} (a number) is required"))
        };
        let (e, nu, eta) = (
            get("youngs_modulus")?,
            get("poisson_ratio")?,
            get("viscosity")?,
        );
        if eta < 0.0 {
            return Err(format!("params.viscosity must be ≥ 0 Pa·s, got {eta}").into());
        }
        Ok(KelvinVoigt {
            elastic: LinearElastic::new(e, nu),
            eta,
        })
    });
    r
}

fn kinetic_energy(world: &mut World) -> f64 {
    let mut q = world.query::<&Particles>();
    q.iter(world)
        .map(|p| {
            (0..p.len())
                .map(|i| 0.5 * p.mass[i] * p.v[i].length_squared())
                .sum::<f64>()
        })
        .sum()
}

#[test]
fn custom_viscoelastic_model_is_used_and_damps_the_bar() {
    let eta = 0.05;
    let elastic: Scene = vibrating_bar();
    let viscous = elastic
        .with_overrides(&[format!(
            "materials.0.model = {{ type = \"custom\", name = \"kelvin_voigt\", params = {{ youngs_modulus = 100.0, poisson_ratio = 0.0, viscosity = {eta} }} }}"
        )])
        .expect("override");
    assert_eq!(viscous.materials[0].model.as_ref().unwrap().law, "custom");

    let models = registry();
    let (mut sim_e, _) = mpm_common::run_with(&elastic, &models, 2);
    let (mut sim_v, _) = mpm_common::run_with(&viscous, &models, 2);
    assert!(
        sim_v
            .listing
            .iter()
            .any(|s| s.name == "update_stress<KelvinVoigt>"),
        "{:?}",
        sim_v.listing
    );
    assert!(!sim_e.listing.iter().any(|s| s.name.contains("KelvinVoigt")));

    let (ke_e, ke_v) = (
        kinetic_energy(&mut sim_e.world),
        kinetic_energy(&mut sim_v.world),
    );
    let (beta, rho, period) = (std::f64::consts::FRAC_PI_2, 1.0, elastic.end_time);
    let expected = (-2.0 * eta * beta * beta * period / rho).exp();
    let ratio = ke_v / ke_e;
    eprintln!(
        "Kelvin–Voigt η = {eta}: KE(T) ratio viscous/elastic = {ratio:.4}, modal theory {expected:.4}"
    );
    assert!(
        (ratio - expected).abs() < 0.01,
        "ratio {ratio} vs theory {expected}"
    );
}

#[test]
fn custom_model_parameter_errors_name_the_field() {
    let s = vibrating_bar()
        .with_overrides(&["materials.0.model = { type = \"custom\", name = \"kelvin_voigt\", params = { youngs_modulus = 100.0 } }".to_string()])
        .unwrap();
    let err = mpmice_systems::setup::build_with(&s, &registry(), 1)
        .err()
        .expect("missing params must fail");
    assert!(
        err.0
            .iter()
            .any(|e| e.field == "materials[0].model" && e.message.contains("poisson_ratio")),
        "{err}"
    );
    let unknown = vibrating_bar()
        .with_overrides(&["materials.0.model = { type = \"custom\", name = \"nope\" }".to_string()])
        .unwrap();
    let err = mpmice_systems::setup::build_with(&unknown, &registry(), 1)
        .err()
        .expect("unknown model must fail");
    assert!(err.0[0].message.contains("kelvin_voigt"), "{err}");
}

/// Bits of the particle state (x, v, F, σ) after `steps` steps of `scene`, and the names of
/// the scheduled systems.
fn state_bits(scene: &Scene, models: &ModelRegistry, steps: usize) -> (Vec<u64>, Vec<String>) {
    let mut sim = mpmice_systems::setup::build_with(scene, models, 2).expect("scene builds");
    let names = sim.listing.iter().map(|e| e.name.clone()).collect();
    for _ in 0..steps {
        sim.step().expect("step");
    }
    let mut q = sim.world.query::<&Particles>();
    let p = q.iter(&sim.world).next().unwrap();
    let vecs = p.x.iter().chain(p.v.iter()).flat_map(|v| v.to_array());
    let mats = p
        .def_grad
        .iter()
        .chain(p.stress.iter())
        .flat_map(|m| m.to_cols_array());
    (vecs.chain(mats).map(f64::to_bits).collect(), names)
}

/// A pointwise model (`register_pointwise`: σ evaluated inside the particle update) and the
/// same model registered with its own stress system (`register`) run bit for bit alike: the
/// fused evaluation is only a bookkeeping change. Linear elastic on the vibrating bar and
/// neo-Hookean through the elastic drop's impact.
#[test]
fn pointwise_and_own_pass_stress_updates_agree_bitwise() {
    use mpmice_scenarios::scenes::mpm::elastic_drop;
    use mpmice_systems::models::NeoHookean;
    let mut r = ModelRegistry::default();
    r.register::<LinearElastic>("linear_elastic_own_pass", |_, p| {
        let get = |k: &str| p.get(k).and_then(|v| v.as_float()).ok_or(k.to_string());
        Ok(LinearElastic::new(
            get("youngs_modulus")?,
            get("poisson_ratio")?,
        ))
    });
    r.register::<NeoHookean>("neo_hookean_own_pass", |m, p| {
        let get = |k: &str| p.get(k).and_then(|v| v.as_float()).ok_or(k.to_string());
        Ok(NeoHookean::new(
            get("youngs_modulus")?,
            get("poisson_ratio")?,
            m.density,
            false,
        ))
    });
    let own_pass = |s: &Scene, name: &str| {
        let model = s.materials[0].model.as_ref().expect("a solid");
        assert!(
            ["linear_elastic", "neo_hookean"].contains(&model.law.as_str()),
            "built-in model expected"
        );
        let constant = |k: &str| model.params[k].as_float().expect("a number");
        let (e, nu) = (constant("youngs_modulus"), constant("poisson_ratio"));
        s.with_overrides(&[format!(
            "materials.0.model = {{ type = \"custom\", name = \"{name}\", params = {{ youngs_modulus = {e:?}, poisson_ratio = {nu:?} }} }}"
        )])
        .unwrap()
    };
    let mut bar = vibrating_bar();
    bar.resolution = 32;
    let mut drop = elastic_drop();
    drop.resolution = 16;
    for (scene, name, steps) in [
        (bar, "linear_elastic_own_pass", 200),
        (drop, "neo_hookean_own_pass", 300),
    ] {
        let (fused, fused_systems) = state_bits(&scene, &r, steps);
        let (separate, separate_systems) = state_bits(&own_pass(&scene, name), &r, steps);
        // the two routes really are different schedules: the own pass is a stress system
        let own = |names: &[String]| names.iter().any(|n| n.starts_with("update_stress<"));
        assert!(
            !own(&fused_systems) && own(&separate_systems),
            "{}: {fused_systems:?} vs {separate_systems:?}",
            scene.name
        );
        assert!(
            fused == separate,
            "{}: the two stress updates differ",
            scene.name
        );
    }
}

/// A model's stress at t = 0 is its σ(F⁰), evaluated when the simulation is built (the stress
/// is otherwise updated at the end of each step, so the first step's internal force needs it).
#[test]
fn initial_stress_is_the_models_stress_at_setup() {
    #[derive(Component)]
    struct Prestressed(f64);
    impl ConstitutiveModel for Prestressed {
        fn update_stress(&mut self, p: &mut Particles, _dt: f64) {
            p.stress
                .fill(glam::DMat3::from_diagonal(glam::DVec3::splat(self.0)));
        }
        fn wave_speed(&self, density: f64) -> f64 {
            (100.0 / density).sqrt()
        }
        fn eos(&self) -> SolidEos {
            LinearElastic::new(100.0, 0.0).eos()
        }
    }
    let mut r = ModelRegistry::default();
    r.register::<Prestressed>("prestressed", |_, _| Ok(Prestressed(-3.5)));
    let s = vibrating_bar()
        .with_overrides(&[
            "materials.0.model = { type = \"custom\", name = \"prestressed\" }".to_string(),
        ])
        .unwrap();
    let mut sim = mpmice_systems::setup::build_with(&s, &r, 1).expect("scene builds");
    let mut q = sim.world.query::<&Particles>();
    let p = q.iter(&sim.world).next().unwrap();
    assert!(!p.stress.is_empty());
    assert!(
        p.stress
            .iter()
            .all(|s| s.x_axis.x == -3.5 && s.z_axis.z == -3.5)
    );
}

/// A model with per-particle history: σ = σ_elastic(F) − h_p I with h_p = Σ_steps κ Δt |L_p|
/// accumulated in the model component (not in the particle columns). Only a checkpoint that
/// carries the model's own state ([`ConstitutiveModel::save_state`]) can restart it bit for bit.
#[derive(Component)]
struct HistoryModel {
    elastic: LinearElastic,
    kappa: f64,
    history: Vec<f64>,
}

impl ConstitutiveModel for HistoryModel {
    fn update_stress(&mut self, p: &mut Particles, dt: f64) {
        self.history.resize(p.len(), 0.0);
        for i in 0..p.len() {
            let l = p.vel_grad[i];
            let rate = l.to_cols_array().iter().map(|x| x * x).sum::<f64>().sqrt();
            self.history[i] += self.kappa * dt * rate;
            p.stress[i] = self.elastic.stress(&p.def_grad[i])
                - glam::DMat3::from_diagonal(glam::DVec3::splat(self.history[i]));
        }
    }

    fn wave_speed(&self, density: f64) -> f64 {
        self.elastic.wave_speed(density)
    }

    fn eos(&self) -> SolidEos {
        self.elastic.eos()
    }

    fn needs_velocity_gradient(&self) -> bool {
        true
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        Some(self.history.iter().flat_map(|h| h.to_le_bytes()).collect())
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        if !bytes.len().is_multiple_of(8) {
            return Err(format!("{} bytes is not a list of f64", bytes.len()));
        }
        self.history = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        Ok(())
    }
}

fn history_scene() -> (Scene, ModelRegistry) {
    let mut r = ModelRegistry::default();
    r.register::<HistoryModel>("history", |_, _| {
        Ok(HistoryModel {
            elastic: LinearElastic::new(100.0, 0.0),
            kappa: 5.0,
            history: Vec::new(),
        })
    });
    let mut s = vibrating_bar()
        .with_overrides(&["materials.0.model = { type = \"custom\", name = \"history\" }".into()])
        .unwrap();
    s.resolution = 16;
    (s, r)
}

fn history_bits(sim: &mut mpmice_engine::sim::Simulation) -> Vec<u64> {
    let mut q = sim.world.query::<(&Particles, &HistoryModel)>();
    let (p, m) = q.single(&sim.world).unwrap();
    let vecs = p.x.iter().chain(p.v.iter()).flat_map(|v| v.to_array());
    let stress = p.stress.iter().flat_map(|m| m.to_cols_array());
    vecs.chain(stress)
        .chain(m.history.iter().copied())
        .map(f64::to_bits)
        .collect()
}

/// 60 steps equal 30 steps + checkpoint + restart + 30 steps bit for bit, history included;
/// restoring into a model that keeps no state is refused with a message naming the file.
#[test]
fn a_model_with_per_particle_history_restarts_bit_for_bit() {
    use mpmice_engine::io::checkpoint;
    let (scene, models) = history_scene();
    let build = || mpmice_systems::setup::build_with(&scene, &models, 2).unwrap();
    let steps = |sim: &mut mpmice_engine::sim::Simulation, n: usize| {
        for _ in 0..n {
            sim.step().unwrap();
        }
    };
    let mut straight = build();
    steps(&mut straight, 60);
    let mut first = build();
    steps(&mut first, 30);
    let dir = std::env::temp_dir().join(format!("mpmice-history-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("history.ck");
    checkpoint::save(&mut first.world, &scene.to_toml(), &ck).unwrap();
    let mut resumed = build();
    checkpoint::restore(&mut resumed.world, &scene.to_toml(), &ck).unwrap();
    steps(&mut resumed, 30);
    let (a, b) = (history_bits(&mut straight), history_bits(&mut resumed));
    assert!(a.iter().any(|&h| f64::from_bits(h) != 0.0));
    assert_eq!(a.len(), b.len());
    assert!(a == b, "the restarted run differs from the straight one");
    let elastic = vibrating_bar();
    let mut other = mpmice_systems::setup::build(&elastic, 1).unwrap();
    let err = checkpoint::restore(&mut other.world, &scene.to_toml(), &ck).unwrap_err();
    assert!(err.contains("history.ck"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
