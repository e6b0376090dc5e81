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
use mpmice_engine::scene::{ConstitutiveSpec, Scene};
use mpmice_scenarios::scenes::mpm::vibrating_bar;
use mpmice_systems::models::{ConstitutiveModel, LinearElastic, ModelRegistry, SolidEos};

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
            return Err(format!("params.viscosity must be ≥ 0 Pa·s, got {eta}"));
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
    assert!(matches!(
        viscous.materials[0].model,
        Some(ConstitutiveSpec::Custom { .. })
    ));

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
