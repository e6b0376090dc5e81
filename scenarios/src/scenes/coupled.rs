//! Built-in MPM–ICE (coupled) scenes: the paper's pressurized thick cylinder (§3; the full
//! specification is validation.md §1.4) and a steel disk at rest in air (density ratio
//! ~7500, the hard case of a heavy solid in a light gas).

use super::ice::{P_ATM, ideal_gas, region};
use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, ExchangeSpec, FaceBc, Fill, HeatSourceSpec, MaterialSpec, Scene, Shape,
    ShapeFunction,
};
use mpmice_systems::models::neo_hookean::NeoHookeanParams;

/// Steel of the cylinder: bulk modulus K (Pa), shear modulus G (Pa), density ρ (kg/m³).
pub const STEEL: (f64, f64, f64) = (117.0e9, 43.8e9, 8900.0);

/// Cylinder radii r_i, r_o (m) and the target inner gauge pressure P (Pa).
pub const CYLINDER: (f64, f64, f64) = (0.5, 1.0, 19.4e6);

/// The air of the cylinder: γ, c_v (J/(kg·K)), T (K).
pub const AIR: (f64, f64, f64) = (1.4, 716.0, 300.0);

/// Young's modulus and Poisson's ratio from K and G: E = 9KG/(3K + G),
/// ν = (3K − 2G)/(2(3K + G)).
pub fn youngs_poisson(k: f64, g: f64) -> (f64, f64) {
    (
        9.0 * k * g / (3.0 * k + g),
        (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
    )
}

/// Steel as a compressible neo-Hookean solid with the tension-safe equilibration EOS.
pub fn steel(regions: Vec<mpmice_engine::scene::Region>) -> MaterialSpec {
    let (k, g, rho) = STEEL;
    let (e, nu) = youngs_poisson(k, g);
    MaterialSpec {
        name: "steel".into(),
        density: rho,
        specific_heat: 716.0,
        model: Some(
            NeoHookeanParams {
                youngs_modulus: e,
                poisson_ratio: nu,
                modified_eos: true,
            }
            .spec(),
        ),
        eos: None,
        viscosity: 0.0,
        particles_per_cell: 2,
        fill: Default::default(),
        regions,
    }
}

/// Specific energy (J/kg) that takes air at ρ₀ from (p₀, T₀) to the gauge pressure `gauge` at
/// constant volume: Δe = (P + p₀)/((γ − 1)ρ₀) − c_v T₀.
pub fn heating_energy(gauge: f64) -> f64 {
    let (gamma, cv, t0) = AIR;
    let rho0 = P_ATM / ((gamma - 1.0) * cv * t0);
    (gauge + P_ATM) / ((gamma - 1.0) * rho0) - cv * t0
}

/// Ramp time of the cylinder's heating (s): constant specific power over about four breathing
/// periods (validation.md §1.4, the recommended ramp).
pub const CYLINDER_RAMP: f64 = 5.0e-3;

/// `cylinder`: the paper's validation (§3). A quarter of a thick steel cylinder (r_i = 0.5,
/// r_o = 1.0 m) on [0, 1.2]² in plane strain, symmetry planes x = 0 and y = 0, the far field
/// held at 1 atm and 300 K at x = 1.2 and y = 1.2. Air inside and outside as two materials (1 atm, 300 K),
/// momentum exchange K = 1e15 among all pairs, no heat exchange. The inner air is heated at a
/// constant specific power for 5 ms until its gauge pressure reaches 19.4 MPa; grid damping
/// 5e3 1/s brings the steel to rest; the run ends 3 ms later. Compressible neo-Hookean steel
/// (K = 117 GPa, G = 43.8 GPa, ρ = 8900 kg/m³), GIMP, 2×2 particles per cell, clipped at
/// the annulus' circles (`fill = "clipped"`); `resolution` = cells across 1.2 m (48:
/// dx = 0.025 m).
pub fn cylinder() -> Scene {
    let (r_i, r_o, gauge) = CYLINDER;
    // the far field pinned at 1 atm (validation.md §1.4's variant of the reference's
    // zero-gradient outflow, with which the outer air's corner went unstable after ~6 ms at
    // 48 cells)
    let far_field = FaceBc::Dirichlet {
        pressure: Some(P_ATM),
        velocity: None,
        temperature: Some(AIR.2),
        density: None,
    };
    let boundaries = BoundarySpec {
        x_lower: FaceBc::Symmetry,
        x_upper: far_field.clone(),
        y_lower: FaceBc::Symmetry,
        y_upper: far_field,
        z_lower: FaceBc::Symmetry,
        z_upper: FaceBc::Symmetry,
    };
    let mut s = Scene::new(
        "cylinder",
        "the paper's pressurized thick steel cylinder in air (MPM–ICE), Lamé solution",
        2,
        48,
        CYLINDER_RAMP + 3.0e-3,
        Domain {
            lower: [0.0; 3],
            upper: [1.2, 1.2, 0.0],
            boundaries,
        },
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
            Effect::ArtificialDamping,
            Effect::HeatSource,
        ],
    );
    s.reference_length = 1.2;
    s.shape_function = ShapeFunction::Gimp;
    s.cfl = 0.25;
    s.damping = 5.0e3;
    s.reference_pressure = P_ATM;
    let centre = [0.0; 3];
    let (gamma, cv, _) = AIR;
    let mut steel = steel(vec![region(Shape::Annulus {
        center: centre,
        inner_radius: r_i,
        outer_radius: r_o,
    })]);
    // the cut sub-cells of the bore and the outer surface hold clipped particles of the
    // annulus' exact area (issue #8: E_Σ below the reference's at every grid);
    // `--set materials.0.fill=centre` gives validation.md §1.4's lattice (the reference's
    // centre rule)
    steel.fill = Fill::Clipped;
    let mut outside = region(Shape::Sphere {
        center: centre,
        radius: r_o,
    });
    outside.volume_fraction = 0.0;
    let outer_air = ideal_gas(
        "outer air",
        gamma,
        cv,
        vec![region(Shape::Everywhere), outside],
    );
    let inner_air = ideal_gas(
        "inner air",
        gamma,
        cv,
        vec![region(Shape::Sphere {
            center: centre,
            radius: r_i,
        })],
    );
    s.materials = vec![steel, outer_air, inner_air];
    s.exchange = ExchangeSpec {
        momentum: vec![1e15; 3],
        heat: Vec::new(),
    };
    s.heat_source = Some(HeatSourceSpec {
        material: 2,
        power: heating_energy(gauge) / CYLINDER_RAMP,
        start: 0.0,
        end: CYLINDER_RAMP,
        min_volume_fraction: 1e-3,
    });
    s.output.frames = 8;
    s.analysis = toml::toml! {
        type = "cylinder"
        center = [0.0, 0.0, 0.0]
        inner_radius = 0.5
        outer_radius = 1.0
        material = 0
        gas = 2
    };
    s
}

/// `steel-disk-in-air`: a steel disk (r = 0.2 m, the cylinder's steel) at rest in air at
/// 1 atm and 300 K, in a closed box (symmetry on every face). Nothing should move: max |u|
/// and the particles' speed stay at round-off although the density ratio is ~7500.
pub fn steel_disk_in_air() -> Scene {
    let mut s = Scene::new(
        "steel-disk-in-air",
        "hard-case: steel disk at rest in air (density ratio 7500), must stay at rest",
        2,
        32,
        2.0e-3,
        Domain {
            lower: [0.0; 3],
            upper: [1.0, 1.0, 0.0],
            boundaries: BoundarySpec::default(),
        },
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
        ],
    );
    s.shape_function = ShapeFunction::Gimp;
    s.cfl = 0.25;
    let (gamma, cv, _) = AIR;
    let disk = Shape::Sphere {
        center: [0.5, 0.5, 0.0],
        radius: 0.2,
    };
    let mut hole = region(disk.clone());
    hole.volume_fraction = 0.0;
    s.materials = vec![
        steel(vec![region(disk)]),
        ideal_gas("air", gamma, cv, vec![region(Shape::Everywhere), hole]),
    ];
    s.exchange = ExchangeSpec {
        momentum: vec![1e15],
        heat: Vec::new(),
    };
    s.analysis = toml::toml! { type = "coupled_health" };
    s.watch_invariants = true;
    s
}
