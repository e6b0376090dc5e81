//! The hard-case battery (issue #9 E, validation.md §3): scenes at the edge of what the method
//! must survive, each built from a validated scene with the one setting pushed that makes it
//! hard, and each with `watch_invariants` on, so every step is held to validation.md §3.0
//! (finite, positive, Σθ = 1, masses, no pressure clamp, no equilibration at its cap, no Δt
//! collapse) and the run stops with a diagnosis at the first violation. The battery's other
//! members live with their family: `steel-disk-in-air` (coupled), `vacuum-tube`,
//! `wall-shock` and `leblanc` (shock tubes).

use super::{coupled, coupled_exchange, shock_tubes};
use mpmice_engine::scene::Scene;

/// `scene` with `sets` applied (fixed, valid overrides of a built-in scene) and the
/// invariant watch on.
fn pushed(scene: Scene, name: &str, description: &str, sets: &[String]) -> Scene {
    let mut s = scene
        .with_overrides(sets)
        .unwrap_or_else(|e| panic!("hard case `{name}`: {e}"));
    s.name = name.into();
    s.description = description.into();
    s.watch_invariants = true;
    s
}

/// Left pressure of the two-gas interface (Pa).
const P_LEFT: f64 = 101_325.0;

/// Air | cold helium at a pressure ratio of 1e5 across the material interface (§3.5, §3.3:
/// every cell holds both gases, the absent one as a trace), momentum exchange 1e15 and heat
/// exchange 1e10 as the reference's MPMICE inputs couple them; exact two-γ Riemann solution.
pub fn two_gas_interface() -> Scene {
    let base = shock_tubes::air_helium();
    let helium = &base.materials[1];
    let (rho_r, cv) = (
        helium.regions[0].density.unwrap_or(0.117683),
        helium.specific_heat,
    );
    let p_r = P_LEFT / 1e5;
    let t_r = p_r / ((5.0 / 3.0 - 1.0) * rho_r * cv);
    pushed(
        base,
        "two-gas-interface",
        "air | helium at a pressure ratio of 1e5 across the material interface, both exchanges",
        &[
            format!("materials.1.regions.0.pressure={p_r:e}"),
            format!("materials.1.regions.0.temperature={t_r:e}"),
            format!("analysis.right.p={p_r:e}"),
            r#"effects=["fluid_flow","momentum_exchange","heat_exchange"]"#.into(),
            "exchange.momentum=[1e15]".into(),
            "exchange.heat=[1e10]".into(),
        ],
    )
}

/// The solid–gas drag box with K = 1e18 (§3.2: KΔt ~ 1e12, far past any explicit limit);
/// the analysis still holds the decay to the exact discrete factor.
pub fn stiff_exchange() -> Scene {
    pushed(
        coupled_exchange::solid_gas_drag(),
        "stiff-exchange",
        "steel/air drag box with momentum exchange K = 1e18 (KΔt ~ 1e12), exact discrete decay",
        &["exchange.momentum=[1e18]".into()],
    )
}

/// A steel disk crossing its cells at 50 m/s through air (§3.3): the cells it leaves go to
/// θ_s → 0 and the solid's mass there to the floor.
pub fn disk_leaving_cells() -> Scene {
    pushed(
        coupled::steel_disk_in_air(),
        "disk-leaving-cells",
        "steel disk crossing its cells at 50 m/s in air: the cells it leaves go to θ_s → 0",
        &["materials.0.regions.0.velocity=[50.0, 0.0, 0.0]".into()],
    )
}

/// A steel disk stretched in air by v_x = 5 sin(k(x − ½)) m/s (§3.4): its cells go into
/// tension, where the gas trace has no positive-pressure state of its own.
pub fn disk_in_tension() -> Scene {
    pushed(
        coupled::steel_disk_in_air(),
        "disk-in-tension",
        "steel disk stretched in air: the solid in tension inside gas (the negative-pressure problem)",
        &[
            "materials.0.regions.0.velocity_profile={ type = \"sine_x\", amplitude = 5.0, \
             wavenumber = 7.853981633974483, origin = 0.5 }"
                .into(),
        ],
    )
}
