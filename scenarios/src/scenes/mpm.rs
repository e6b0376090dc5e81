//! Built-in MPM (solid-only) scenes: the vibrating bar (exact solution), Sulsky's colliding
//! disks, a soft block dropped on a floor, the throughput benchmark block, and the MPM twin of
//! the paper's pressurised cylinder. All follow the
//! scene conventions (`resolution`, `end_time`, `shape_function`): particle counts and the grid
//! derive from `resolution`.

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, FaceBc, Fill, LawSpec, LoadSpec, MaterialSpec, RampShape, Region, Scene,
    Shape, ShapeFunction, VelocityProfile,
};
use mpmice_systems::models::linear_elastic::LinearElasticParams;
use mpmice_systems::models::neo_hookean::NeoHookeanParams;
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

fn solid(name: &str, density: f64, model: LawSpec, regions: Vec<Region>) -> MaterialSpec {
    MaterialSpec {
        name: name.into(),
        density,
        specific_heat: 716.0,
        model: Some(model),
        eos: None,
        viscosity: 0.0,
        particles_per_cell: 2,
        fill: Default::default(),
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
        LinearElasticParams {
            youngs_modulus: e,
            poisson_ratio: 0.0,
        }
        .spec(),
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
        LinearElasticParams {
            youngs_modulus: 1000.0,
            poisson_ratio: 0.3,
        }
        .spec(),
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
        NeoHookeanParams {
            youngs_modulus: 3.0e4,
            poisson_ratio: 0.3,
            modified_eos: false,
        }
        .spec(),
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
        LinearElasticParams {
            youngs_modulus: 1.0e3,
            poisson_ratio: 0.2,
        }
        .spec(),
        vec![block],
    ));
    s
}

/// `bench-block` at its default n = 128 (16 384 particles).
pub fn bench_block() -> Scene {
    bench_block_n(128)
}

/// `bench-block-3d`: the same problem in 3D, the block [0.25, 0.75]³ in the unit cube with
/// 2 × 2 × 2 particles per cell (n³ particles), slip walls on all six faces, gravity along −y;
/// default n = 64 (262 144 particles; issue #10 reports n = 128, 2.1 M particles).
pub fn bench_block_3d() -> Scene {
    let mut s = bench_block_n(64);
    s.name = "bench-block-3d".into();
    s.description = "throughput benchmark: elastic block under gravity in 3D, n³ particles".into();
    s.dimension = 3;
    s.domain.upper[2] = 1.0;
    for r in &mut s.materials[0].regions {
        if let Shape::Box { lower, upper } = &mut r.shape {
            (lower[2], upper[2]) = (0.25, 0.75);
        }
    }
    s
}

/// The paper's steel cylinder (validation.md §1.1, §1.4): bore radius r_i (m), outer radius
/// r_o (m), bulk modulus K (Pa), shear modulus G (Pa), density ρ (kg/m³), final bore gauge
/// pressure P (Pa).
pub const CYLINDER: (f64, f64, f64, f64, f64, f64) = (0.5, 1.0, 117.0e9, 43.8e9, 8900.0, 19.4e6);

/// The MPM-only twin of the pressurised cylinder (validation.md §1.2 "MPM-only twin", §1.4):
/// a quarter annulus r_i = 0.5 ≤ r ≤ r_o = 1 m of steel (compressible neo-Hookean, K = 117
/// GPa, G = 43.8 GPa, i.e. E = 9KG/(3K+G), ν = (3K−2G)/(2(3K+G))), ρ = 8900 kg/m³, in plane
/// strain on [0, 1.2]² (the coupled case's domain), rollers (symmetry) at x = 0 and y = 0,
/// uGIMP with 2 × 2 particles per cell clipped at the circles (`fill = "clipped"`, the coupled
/// cylinder's layout), grid damping c = 5·10³ 1/s (ζ ≈ 0.5 for the breathing
/// mode). The bore carries the gauge pressure P = 19.4 MPa, raised by a cosine ramp over
/// 5 ms and held for 3 ms (end 8 ms). `resolution` counts cells over 1.2 m (48: Δx = 0.025 m).
pub fn cylinder_mpm() -> Scene {
    let (ri, ro, k, g, rho, p) = CYLINDER;
    let ramp = 5.0e-3;
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.2, 1.2, 0.0],
        boundaries: BoundarySpec {
            x_lower: FaceBc::Symmetry,
            y_lower: FaceBc::Symmetry,
            x_upper: FaceBc::ZeroGradient,
            y_upper: FaceBc::ZeroGradient,
            ..Default::default()
        },
    };
    let mut s = scene(
        "cylinder-mpm",
        "MPM twin of the pressurised thick steel cylinder: quarter annulus, plane strain, ramped bore pressure, Lamé solution",
        2,
        48,
        ramp + 3.0e-3,
        domain,
    );
    s.reference_length = 1.2;
    s.effects
        .extend([Effect::ArtificialDamping, Effect::SurfacePressure]);
    s.damping = 5.0e3;
    let annulus = region(
        Shape::Annulus {
            center: [0.0; 3],
            inner_radius: ri,
            outer_radius: ro,
        },
        [0.0; 3],
    );
    let mut steel = solid(
        "steel",
        rho,
        NeoHookeanParams {
            youngs_modulus: 9.0 * k * g / (3.0 * k + g),
            poisson_ratio: (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
            modified_eos: true,
        }
        .spec(),
        vec![annulus],
    );
    // the coupled cylinder's layout: clipped particles in the sub-cells the circles cut
    steel.fill = Fill::Clipped;
    s.materials.push(steel);
    s.loads.push(LoadSpec::Pressure {
        material: 0,
        center: [0.0; 3],
        radius: ri,
        pressure: p,
        ramp_time: ramp,
        ramp: RampShape::Cosine,
    });
    s.analysis = table(&[
        ("type", "cylinder".into()),
        (
            "center",
            toml::Value::Array(vec![0.0.into(), 0.0.into(), 0.0.into()]),
        ),
        ("inner_radius", ri.into()),
        ("outer_radius", ro.into()),
        ("sample_window", 5.0e-4.into()),
    ]);
    s
}
