//! A fluid equation of state defined outside the crates: a Noble–Abel gas
//! p = ρRT/(1 − bρ) with covolume b, R = (γ − 1) c_v and e = c_v T, registered through
//! `ModelRegistry::register_fluid_eos` and selected by a scene with
//! `eos = { type = "noble_abel", gamma = ..., covolume = ... }`. Nothing in `engine` or
//! `systems` knows about it.
//!
//! Check that its physics is the one used: a uniform gas at rest stays at the pressure the
//! plug-in gives for its ρ and T (the ideal gas would give 1 − bρ = 0.8 of it), and the time
//! step is the acoustic CFL step with the plug-in's sound speed c² = γp/(ρ(1 − bρ)). The
//! `custom` spelling selects the same law, and bad parameters are rejected naming the field
//! and the allowed range.

// Range checks are written `!(x > 1.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use mpmice_engine::components::SharedCells;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::Scene;
use mpmice_systems::eos::FluidEosLaw;
use mpmice_systems::law_params::ParamError;
use mpmice_systems::models::ModelRegistry;

/// Noble–Abel gas: an ideal gas whose molecules fill the covolume b (m³/kg).
#[derive(Debug)]
struct NobleAbel {
    gamma: f64,
    covolume: f64,
    cv: f64,
}

impl NobleAbel {
    fn r_gas(&self) -> f64 {
        (self.gamma - 1.0) * self.cv
    }
}

impl FluidEosLaw for NobleAbel {
    fn pressure(&self, rho: f64, temp: f64) -> f64 {
        rho * self.r_gas() * temp / (1.0 - self.covolume * rho)
    }
    fn dp_drho(&self, rho: f64, temp: f64) -> f64 {
        let free = 1.0 - self.covolume * rho;
        self.r_gas() * temp / (free * free)
    }
    fn density(&self, p: f64, temp: f64) -> f64 {
        p / (self.r_gas() * temp + self.covolume * p)
    }
    fn sound_speed_sq(&self, rho: f64, temp: f64) -> f64 {
        self.gamma * self.pressure(rho, temp) / (rho * (1.0 - self.covolume * rho))
    }
    fn thermal_expansivity(&self, rho: f64, temp: f64) -> f64 {
        let p = self.pressure(rho, temp);
        self.r_gas() / (self.r_gas() * temp + self.covolume * p)
    }
    fn internal_energy(&self, _rho: f64, temp: f64) -> f64 {
        self.cv * temp
    }
    fn temperature(&self, _rho: f64, e: f64) -> f64 {
        e / self.cv
    }
    fn cv(&self) -> f64 {
        self.cv
    }
}

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::default();
    r.register_fluid_eos::<NobleAbel>("noble_abel", |material, params| {
        if let Some(key) = params.keys().find(|k| *k != "gamma" && *k != "covolume") {
            return Err(ParamError::new(key.as_str(), "unknown parameter"));
        }
        let number = |k: &str| {
            params
                .get(k)
                .and_then(|v| v.as_float())
                .ok_or_else(|| ParamError::new(k, "a number is required"))
        };
        let (gamma, covolume) = (number("gamma")?, number("covolume")?);
        if !(gamma > 1.0) {
            return Err(ParamError::new(
                "gamma",
                format!("must be > 1, got {gamma}"),
            ));
        }
        let max = 1.0 / material.density;
        if !(covolume >= 0.0 && covolume < max) {
            return Err(ParamError::new(
                "covolume",
                format!("must be in [0, 1/density) = [0, {max}) m³/kg, got {covolume}"),
            ));
        }
        Ok(NobleAbel {
            gamma,
            covolume,
            cv: material.specific_heat,
        })
    });
    r
}

const RHO: f64 = 200.0;
const TEMP: f64 = 300.0;
const CV: f64 = 716.0;
const GAMMA: f64 = 1.4;
const COVOLUME: f64 = 1e-3;

/// A 1D box of the gas at rest, uniform ρ and T.
fn gas_box(eos: &str) -> Scene {
    Scene::from_toml(&format!(
        r#"
name = "noble-abel-box"
dimension = 1
resolution = 20
end_time = 1.0
effects = ["fluid_flow"]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [1.0, 0.0, 0.0]
[[materials]]
name = "dense gas"
density = {RHO:?}
specific_heat = {CV:?}
eos = {eos}
[[materials.regions]]
shape = {{ type = "everywhere" }}
temperature = {TEMP:?}
density = {RHO:?}
"#
    ))
    .expect("scene parses")
}

const INLINE: &str = r#"{ type = "noble_abel", gamma = 1.4, covolume = 1e-3 }"#;

/// Interior-cell pressures and the time step after `steps` steps.
fn run(scene: &Scene, steps: usize) -> (Vec<f64>, f64) {
    let mut sim = mpmice_systems::setup::build_with(scene, &registry(), 1).expect("scene builds");
    for _ in 0..steps {
        sim.step().expect("step");
    }
    let grid = sim.world.resource::<GridRes>().0.clone();
    let press = &sim.world.resource::<SharedCells>().press;
    let p = grid.interior_cells().map(|c| press[c]).collect();
    (p, sim.world.resource::<SimClock>().dt)
}

#[test]
fn uniform_gas_stays_at_the_plug_in_pressure_and_steps_at_its_sound_speed() {
    let law = NobleAbel {
        gamma: GAMMA,
        covolume: COVOLUME,
        cv: CV,
    };
    let p_law = law.pressure(RHO, TEMP);
    let p_ideal = RHO * (GAMMA - 1.0) * CV * TEMP;
    assert!((p_ideal / p_law - (1.0 - COVOLUME * RHO)).abs() < 1e-12);

    let scene = gas_box(INLINE);
    let (press, dt) = run(&scene, 40);
    assert_eq!(press.len(), 20);
    for p in &press {
        assert!(
            ((p - p_law) / p_law).abs() < 1e-12,
            "cell pressure {p} Pa, Noble–Abel {p_law} Pa (ideal gas {p_ideal} Pa)"
        );
    }
    // Δt = CFL·Δx/c at rest, with the plug-in's c
    let c = law.sound_speed_sq(RHO, TEMP).sqrt();
    let expected = scene.cfl * (1.0 / 20.0) / c;
    assert!(
        ((dt - expected) / expected).abs() < 1e-12,
        "Δt = {dt} s, CFL·Δx/c = {expected} s (c = {c} m/s)"
    );

    // the `custom` spelling selects the same law and gives the same state bit for bit
    let custom = gas_box(
        r#"{ type = "custom", name = "noble_abel", params = { gamma = 1.4, covolume = 1e-3 } }"#,
    );
    assert_eq!(run(&custom, 40), (press, dt));
}

#[test]
fn bad_plug_in_parameters_are_rejected_naming_the_field_and_range() {
    let cases = [
        (
            r#"{ type = "noble_abel", gamma = 1.4, covolume = -1e-3 }"#,
            "materials[0].eos.covolume",
            "[0, 1/density)",
        ),
        (
            r#"{ type = "noble_abel", gamma = 1.4, covolume = 0.01 }"#,
            "materials[0].eos.covolume",
            "[0, 1/density)",
        ),
        (
            r#"{ type = "noble_abel", gamma = 0.9, covolume = 1e-3 }"#,
            "materials[0].eos.gamma",
            "> 1",
        ),
        (
            r#"{ type = "noble_abel", gamma = 1.4 }"#,
            "materials[0].eos.covolume",
            "required",
        ),
        (
            r#"{ type = "custom", name = "noble_abel", params = { gamma = 1.4, covolume = -1.0 } }"#,
            "materials[0].eos.params.covolume",
            "[0, 1/density)",
        ),
    ];
    for (eos, field, range) in cases {
        let scene = gas_box(eos);
        let errors = registry().validate(&scene).expect_err(eos).0;
        assert!(
            errors
                .iter()
                .any(|e| e.field == field && e.message.contains(range)),
            "{eos}: {errors:?}"
        );
        // building the simulation refuses it the same way
        let built = mpmice_systems::setup::build_with(&scene, &registry(), 1);
        assert!(built.is_err(), "{eos}: built");
    }
    // without the registration the EOS is unknown, and the message lists the known ones
    let errors = ModelRegistry::default()
        .validate(&gas_box(INLINE))
        .expect_err("unregistered")
        .0;
    assert!(
        errors.iter().any(|e| e.field == "materials[0].eos"
            && e.message.contains("noble_abel")
            && e.message.contains("ideal_gas")),
        "{errors:?}"
    );
}
