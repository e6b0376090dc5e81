//! Built-in MPM (solid-only) scenes: the vibrating bar (exact solution), Sulsky's colliding
//! disks, a soft block dropped on a floor, and the throughput benchmark block. All follow the
//! scene conventions (`resolution`, `end_time`, `shape_function`): particle counts and the grid
//! derive from `resolution`.

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, ConstitutiveSpec, Domain, FaceBc, MaterialSpec, Region, Scene, Shape,
    ShapeFunction, VelocityProfile,
};
use std::f64::consts::PI;

fn scene(
    name: &str,
    description: &str,
    dimension: usize,
    resolution: usize,
    end_time: f64,
    domain: Domain,
) -> Scene {
    Scene::new(
        name,
        description,
        dimension,
        resolution,
        end_time,
        domain,
        vec![Effect::SolidMechanics],
    )
}

fn solid(name: &str, density: f64, model: ConstitutiveSpec, regions: Vec<Region>) -> MaterialSpec {
    MaterialSpec {
        name: name.into(),
        density,
        specific_heat: 716.0,
        model: Some(model),
        eos: None,
        viscosity: 0.0,
        particles_per_cell: 2,
        regions,
    }
}

fn region(shape: Shape, velocity: [f64; 3]) -> Region {
    Region {
        shape,
        velocity,
        velocity_profile: None,
        temperature: 300.0,
        pressure: None,
        density: None,
        volume_fraction: 1.0,
        volume_fraction_profile: None,
    }
}

fn table(pairs: &[(&str, toml::Value)]) -> toml::Table {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

/// Parameters of the vibrating bar: length L (m), Young's modulus E (Pa), density ρ (kg/m³),
/// velocity amplitude v0 (m/s).
pub const BAR: (f64, f64, f64, f64) = (1.0, 100.0, 1.0, 0.1);

/// 1D elastic bar fixed at x = 0, free at x = L, vibrating in its first mode:
/// v = v0 cos(ωt) sin(βX), β = π/(2L), ω = β√(E/ρ). One period. Small-strain linear elastic,
/// ν = 0 (uniaxial). The grid spans [0, 1.25 L] so the free end is free.
pub fn vibrating_bar() -> Scene {
    let (l, e, rho, v0) = BAR;
    let beta = PI / (2.0 * l);
    let omega = beta * (e / rho).sqrt();
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.25 * l, 0.0, 0.0],
        boundaries: BoundarySpec {
            x_lower: FaceBc::Wall,
            x_upper: FaceBc::ZeroGradient,
            ..Default::default()
        },
    };
    let mut s = scene(
        "vibrating-bar",
        "1D elastic bar, fixed-free, first mode; exact v = v0 cos(ωt) sin(βX)",
        1,
        32,
        2.0 * PI / omega,
        domain,
    );
    s.reference_length = l;
    let mut r = region(
        Shape::Box {
            lower: [0.0; 3],
            upper: [l, 0.0, 0.0],
        },
        [0.0; 3],
    );
    r.velocity_profile = Some(VelocityProfile::SineX {
        amplitude: v0,
        wavenumber: beta,
        origin: 0.0,
    });
    s.materials.push(solid(
        "bar",
        rho,
        ConstitutiveSpec::LinearElastic {
            youngs_modulus: e,
            poisson_ratio: 0.0,
        },
        vec![r],
    ));
    s.analysis = table(&[
        ("type", "vibrating_bar".into()),
        ("amplitude", v0.into()),
        ("wavenumber", beta.into()),
        ("omega", omega.into()),
        ("samples", 20.into()),
    ]);
    s
}

/// Sulsky, Chen & Schreyer (1994): two elastic disks (plane strain) approach, collide and
/// rebound. 1×1 m, radius 0.2 m, velocities ±(0.1, 0.1) m/s, E = 1000 Pa, ν = 0.3,
/// ρ = 1000 kg/m³, t = 3 s. One material (the disks interact through the common grid field).
pub fn colliding_disks() -> Scene {
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.0, 1.0, 0.0],
        boundaries: BoundarySpec::default(),
    };
    let mut s = scene(
        "colliding-disks",
        "Sulsky's two elastic disks colliding (plane strain)",
        2,
        20,
        3.0,
        domain,
    );
    let (r0, v) = (0.2, 0.1);
    let disks = vec![
        region(
            Shape::Sphere {
                center: [0.25, 0.25, 0.0],
                radius: r0,
            },
            [v, v, 0.0],
        ),
        region(
            Shape::Sphere {
                center: [0.75, 0.75, 0.0],
                radius: r0,
            },
            [-v, -v, 0.0],
        ),
    ];
    s.materials.push(solid(
        "disks",
        1000.0,
        ConstitutiveSpec::LinearElastic {
            youngs_modulus: 1000.0,
            poisson_ratio: 0.3,
        },
        disks,
    ));
    s.analysis = table(&[
        ("type", "colliding_disks".into()),
        (
            "center_a",
            toml::Value::Array(vec![0.25.into(), 0.25.into()]),
        ),
        (
            "center_b",
            toml::Value::Array(vec![0.75.into(), 0.75.into()]),
        ),
        ("radius", r0.into()),
    ]);
    s
}

/// A soft neo-Hookean block (0.3 × 0.3 m, E = 3·10⁴ Pa, ν = 0.3, ρ = 1000 kg/m³) dropped from
/// 0.4 m onto a fixed floor (wall at y = 0) under gravity: large deformation at impact.
pub fn elastic_drop() -> Scene {
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.0, 1.0, 0.0],
        boundaries: BoundarySpec {
            y_lower: FaceBc::Wall,
            ..Default::default()
        },
    };
    let mut s = scene(
        "elastic-drop",
        "soft neo-Hookean block falling onto a fixed floor",
        2,
        32,
        0.8,
        domain,
    );
    s.effects.push(Effect::Gravity);
    s.gravity = [0.0, -9.8, 0.0];
    let block = region(
        Shape::Box {
            lower: [0.35, 0.4, 0.0],
            upper: [0.65, 0.7, 0.0],
        },
        [0.0; 3],
    );
    s.materials.push(solid(
        "block",
        1000.0,
        ConstitutiveSpec::NeoHookean {
            youngs_modulus: 3.0e4,
            poisson_ratio: 0.3,
            modified_eos: false,
        },
        vec![block],
    ));
    s.analysis = table(&[("type", "elastic_drop".into())]);
    s
}

/// The standard throughput problem at `n` × `n` cells: an elastic block filling
/// [0.25, 0.75]² with 2 × 2 particles per cell (n² particles), ρ = 1, E = 10³, ν = 0.2,
/// gravity 9.8 m/s² downward, slip walls, Δt = 10⁻⁴·128/n (fixed), linear shape functions.
///
/// `bench-block` is this at n = 128; `fixed_dt_resolution = n` makes `--set resolution=N`
/// rescale Δt to 10⁻⁴·128/N.
pub fn bench_block_n(n: usize) -> Scene {
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.0, 1.0, 0.0],
        boundaries: BoundarySpec::default(),
    };
    let mut s = scene(
        "bench-block",
        "throughput benchmark: elastic block under gravity, n² particles",
        2,
        n,
        0.05,
        domain,
    );
    s.shape_function = ShapeFunction::Linear;
    s.fixed_dt = Some(1e-4 * 128.0 / n as f64);
    s.fixed_dt_resolution = Some(n);
    s.effects.push(Effect::Gravity);
    s.gravity = [0.0, -9.8, 0.0];
    s.output.frames = 0;
    let block = region(
        Shape::Box {
            lower: [0.25, 0.25, 0.0],
            upper: [0.75, 0.75, 0.0],
        },
        [0.0; 3],
    );
    s.materials.push(solid(
        "block",
        1.0,
        ConstitutiveSpec::LinearElastic {
            youngs_modulus: 1.0e3,
            poisson_ratio: 0.2,
        },
        vec![block],
    ));
    s
}

/// `bench-block` at its default n = 128 (16 384 particles).
pub fn bench_block() -> Scene {
    bench_block_n(128)
}
