//! `rayleigh-plate` (validation.md §2C F6): Stokes' first problem with an MPM plate. A steel
//! plate (K = 117 GPa, G = 43.8 GPa, ρ = 8900 kg/m³, 2×2 particles per cell) fills
//! y ≤ y_p = H/10 across a periodic x axis and moves at U = 10 m/s along x from t = 0; air
//! (γ = 1.4, 1 atm, 300 K, μ = 1e-4 Pa·s) above it is at rest. Momentum and heat exchange
//! K = H = 1e15, no gravity. Symmetry at y = 0 (the plate slides: only v_y is held) and at
//! y = H (no shear stress; the layer never gets there). The no-slip condition on the plate
//! exists only through the exchange, and the shear reaches the gas through the viscous term
//! of the cell next to the plate, so the gas must follow u = U erfc((y − y_p)/(2√(νt)))
//! (`exact::rayleigh`), ν = μ/ρ_air.
//!
//! What the reference implementation runs (`inputs/MPMICE/rayleigh.ups`): a 0.01 m square,
//! 10 × 100 cells, periodic x, zero-gradient y faces, the plate at y ≤ 0.001 m, second-order
//! advection, CFL 0.2, to 2 ms (the layer grows to δ = 2√(νt) = 0.82 mm, 8 cells). The time
//! step is the steel's acoustic one, Δt ≈ CFL Δy/c_s (c_s ≈ 4.4 km/s), so that run takes
//! ~4e5 steps. The problem depends on its parameters only through ν/(c_s H) at a given number
//! of cells across δ, and this scene keeps every material parameter and shrinks the box
//! instead: H = 50 µm, y_p = 5 µm, x one fifth of H wide (8 cells at the default 40 cells
//! over H, Δ = 1.25 µm), to the time at which δ = (H − y_p)/4 (t = 0.373 µs, 6641 steps,
//! 2 s on 2 cores; the plate crosses the periodic x faces about once). The reference's own
//! box is `--set` away (`domain.upper`, `materials[0].regions[0].shape`, `reference_length`,
//! `end_time`; the analysis reads U and the plate's top from the plate's region).

use super::coupled::{AIR, steel};
use super::ice::{P_ATM, ideal_gas, region};
use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, ExchangeSpec, FaceBc, Scene, Shape, ShapeFunction,
};

/// Height H of the box (m); `resolution` counts cells over it.
pub const HEIGHT: f64 = 5.0e-5;
/// Top of the plate y_p (m).
pub const PLATE_TOP: f64 = 0.1 * HEIGHT;
/// Width of the periodic x axis (m).
pub const WIDTH: f64 = 0.2 * HEIGHT;
/// The plate's speed U (m/s).
pub const PLATE_SPEED: f64 = 10.0;
/// The air's dynamic viscosity μ (Pa·s), as the reference's.
pub const AIR_VISCOSITY: f64 = 1.0e-4;
/// Cells over H by default (the plate 4 cells thick, δ 9 cells at the end).
pub const DEFAULT_RESOLUTION: usize = 40;

/// The air's density at 1 atm and 300 K (kg/m³).
pub fn air_density() -> f64 {
    let (gamma, cv, t0) = AIR;
    P_ATM / ((gamma - 1.0) * cv * t0)
}

/// The time at which δ = 2√(νt) is a quarter of the air's height H − y_p (s).
pub fn end_time() -> f64 {
    let nu = AIR_VISCOSITY / air_density();
    let delta = 0.25 * (HEIGHT - PLATE_TOP);
    delta * delta / (4.0 * nu)
}

/// `rayleigh-plate`: see the module doc.
pub fn rayleigh_plate() -> Scene {
    let mut s = Scene::new(
        "rayleigh-plate",
        "Stokes' first problem driven by a steel MPM plate at 10 m/s under air (periodic x), no-slip by exchange only, exact erfc profile",
        2,
        DEFAULT_RESOLUTION,
        end_time(),
        Domain {
            lower: [0.0; 3],
            upper: [WIDTH, HEIGHT, 0.0],
            boundaries: BoundarySpec {
                x_lower: FaceBc::Periodic,
                x_upper: FaceBc::Periodic,
                y_lower: FaceBc::Symmetry,
                y_upper: FaceBc::Symmetry,
                ..BoundarySpec::default()
            },
        },
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
            Effect::HeatExchange,
            Effect::Viscosity,
        ],
    );
    s.reference_length = HEIGHT;
    s.shape_function = ShapeFunction::Gimp;
    s.advection_order = 2;
    s.cfl = 0.2;
    s.reference_pressure = P_ATM;
    let mut plate = region(Shape::Box {
        lower: [0.0, 0.0, 0.0],
        upper: [WIDTH, PLATE_TOP, 0.0],
    });
    plate.velocity = [PLATE_SPEED, 0.0, 0.0];
    let mut solid = steel(vec![plate]);
    solid.specific_heat = 386.0;
    let (gamma, cv, _) = AIR;
    let mut air_region = region(Shape::Everywhere);
    air_region.pressure = Some(P_ATM);
    let mut air = ideal_gas("air", gamma, cv, vec![air_region]);
    air.viscosity = AIR_VISCOSITY;
    s.materials = vec![solid, air];
    s.exchange = ExchangeSpec {
        momentum: vec![1e15],
        heat: vec![1e15],
    };
    s.output.frames = 0;
    s.analysis = toml::toml! {
        type = "rayleigh_plate"
        plate = 0
        gas = 1
    };
    s
}
