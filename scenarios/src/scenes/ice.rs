//! Fluid-only (ICE) scenes: advection of a smooth bump, a hydrostatic column and the
//! two-gas throughput benchmark.

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, ExchangeSpec, FaceBc, MaterialSpec, Region, ScalarProfile, Scene, Shape,
};
use mpmice_systems::eos::ideal_gas::IdealGasParams;

/// 1 atm (Pa).
pub const P_ATM: f64 = 101_325.0;

/// A region with the given shape and defaults (at rest, 300 K, θ = 1).
pub fn region(shape: Shape) -> Region {
    Region {
        shape,
        velocity: [0.0; 3],
        velocity_profile: None,
        temperature: 300.0,
        pressure: None,
        density: None,
        volume_fraction: 1.0,
        volume_fraction_profile: None,
    }
}

/// An ideal gas material with the given regions.
pub fn ideal_gas(name: &str, gamma: f64, cv: f64, regions: Vec<Region>) -> MaterialSpec {
    MaterialSpec {
        name: name.into(),
        density: P_ATM / ((gamma - 1.0) * cv * 300.0),
        specific_heat: cv,
        model: None,
        eos: Some(IdealGasParams { gamma }.spec()),
        viscosity: 0.0,
        particles_per_cell: 2,
        fill: Default::default(),
        regions,
    }
}

/// Every face with the same BC.
pub fn all_faces(bc: FaceBc) -> BoundarySpec {
    BoundarySpec {
        x_lower: bc.clone(),
        x_upper: bc.clone(),
        y_lower: bc.clone(),
        y_upper: bc.clone(),
        z_lower: bc.clone(),
        z_upper: bc,
    }
}

/// A fluid scene skeleton.
#[allow(clippy::too_many_arguments)]
pub fn fluid_scene(
    name: &str,
    description: &str,
    dimension: usize,
    resolution: usize,
    upper: [f64; 3],
    end_time: f64,
    effects: Vec<Effect>,
    boundaries: BoundarySpec,
    materials: Vec<MaterialSpec>,
) -> Scene {
    let mut s = Scene::new(
        name,
        description,
        dimension,
        resolution,
        end_time,
        Domain {
            lower: [0.0; 3],
            upper,
            boundaries,
        },
        effects,
    );
    s.reference_pressure = P_ATM;
    s.materials = materials;
    s
}

/// Advection speed of the `advect` scene (m/s).
pub const ADVECT_SPEED: f64 = 100.0;

/// `advect`: a smooth Gaussian bump of air volume fraction (θ = 0.2 + 0.6 e^{−(x−½)²/w²}, w = 0.12 m,
/// helium fills the rest) at uniform 1 atm and 300 K, carried once around a periodic 1 m
/// box at 100 m/s. Both gases are at the same p and T, so the equilibrium pressure and the
/// velocity stay uniform while the mixture density ρ̄ = Σ θ_m ρ_m travels; the exact final
/// state is the initial one.
pub fn advect() -> Scene {
    let bump = |sign: f64| ScalarProfile::Gaussian {
        amplitude: sign * 0.6,
        center: [0.5, 0.0, 0.0],
        width: 0.12,
    };
    let mut air = region(Shape::Everywhere);
    air.velocity = [ADVECT_SPEED, 0.0, 0.0];
    air.pressure = Some(P_ATM);
    air.volume_fraction = 0.2;
    air.volume_fraction_profile = Some(bump(1.0));
    let mut helium = air.clone();
    helium.volume_fraction = 0.8;
    helium.volume_fraction_profile = Some(bump(-1.0));
    let mut s = fluid_scene(
        "advect",
        "smooth volume-fraction (density) bump carried once around a periodic box at 100 m/s",
        1,
        64,
        [1.0, 0.0, 0.0],
        1.0 / ADVECT_SPEED,
        vec![Effect::FluidFlow],
        all_faces(FaceBc::Periodic),
        vec![
            ideal_gas("air", 1.4, 716.0, vec![air]),
            ideal_gas("helium", 5.0 / 3.0, 3116.0, vec![helium]),
        ],
    );
    s.analysis = toml::toml! { type = "advect" };
    s
}

/// `hydrostatic`: an isothermal air column (1000 m, g = 9.81 m/s² along −y, symmetry walls)
/// initialised in discrete hydrostatic balance (1 atm at the top cell); the velocity must
/// stay at round-off level.
pub fn hydrostatic() -> Scene {
    let mut air = region(Shape::Everywhere);
    air.pressure = Some(P_ATM);
    let mut s = fluid_scene(
        "hydrostatic",
        "isothermal air column under gravity in discrete hydrostatic balance",
        2,
        32,
        [125.0, 1000.0, 0.0],
        10.0,
        vec![Effect::FluidFlow, Effect::Gravity],
        all_faces(FaceBc::Symmetry),
        vec![ideal_gas("air", 1.4, 716.0, vec![air])],
    );
    s.reference_length = 1000.0;
    s.gravity = [0.0, -9.81, 0.0];
    s.analysis = toml::toml! { type = "hydrostatic" };
    s
}

/// `bench-gas`: 2D periodic unit box, n×n cells (`resolution` = n), air and helium mixed by a
/// smooth blob of volume fraction, uniform flow (50, 30) m/s, a 2-atm pressure pulse in a
/// disk, second-order advection, momentum and heat exchange.
pub fn bench_gas() -> Scene {
    let blob = |sign: f64| ScalarProfile::Gaussian {
        amplitude: sign * 0.4,
        center: [0.5, 0.5, 0.0],
        width: 0.2,
    };
    let mut base = region(Shape::Everywhere);
    base.velocity = [50.0, 30.0, 0.0];
    base.pressure = Some(P_ATM);
    base.volume_fraction = 0.5;
    let mut pulse = base.clone();
    pulse.shape = Shape::Sphere {
        center: [0.3, 0.3, 0.0],
        radius: 0.1,
    };
    pulse.pressure = Some(2.0 * P_ATM);
    let gas = |sign: f64, name: &str, gamma: f64, cv: f64| {
        let regions = [&base, &pulse]
            .iter()
            .map(|r| {
                let mut r = (*r).clone();
                r.volume_fraction_profile = Some(blob(sign));
                r
            })
            .collect();
        ideal_gas(name, gamma, cv, regions)
    };
    let mut s = fluid_scene(
        "bench-gas",
        "throughput benchmark: two ideal gases, 2D periodic, 2nd order, both exchanges",
        2,
        256,
        [1.0, 1.0, 0.0],
        1e-3,
        vec![
            Effect::FluidFlow,
            Effect::MomentumExchange,
            Effect::HeatExchange,
        ],
        all_faces(FaceBc::Periodic),
        vec![
            gas(1.0, "air", 1.4, 716.0),
            gas(-1.0, "helium", 5.0 / 3.0, 3116.0),
        ],
    );
    s.exchange = ExchangeSpec {
        momentum: vec![1e5],
        heat: vec![1e5],
    };
    s.output.frames = 0;
    s.output.vtk = false;
    s
}

/// `bench-gas-3d`: `bench-gas` in the periodic unit cube, n³ cells (default n = 64, 262 144
/// cells; issue #10 reports n = 128): the blob and the pressure pulse are spheres (centres
/// at z = 0.5 and 0.3), the flow (50, 30, 0) m/s.
pub fn bench_gas_3d() -> Scene {
    let mut s = bench_gas();
    s.name = "bench-gas-3d".into();
    s.description =
        "throughput benchmark: two ideal gases, 3D periodic, 2nd order, both exchanges".into();
    s.dimension = 3;
    s.resolution = 64;
    s.domain.upper[2] = 1.0;
    for m in &mut s.materials {
        for r in &mut m.regions {
            if let Shape::Sphere { center, .. } = &mut r.shape {
                center[2] = 0.3;
            }
            if let Some(ScalarProfile::Gaussian { center, .. }) = &mut r.volume_fraction_profile {
                center[2] = 0.5;
            }
        }
    }
    s
}
