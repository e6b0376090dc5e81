//! Built-in ICE shock tubes and the uniform exchange-relaxation box (paper §2.2, steps 2–12
//! on fluids only; validation I1, I4, F4/F5):
//!
//! * `sod`: the classical non-dimensional Sod tube, (ρ, u, p) = (1, 0, 1) | (0.125, 0, 0.1),
//!   γ = 1.4, t = 0.2; c_v = 1/(γ − 1) so that T = p/ρ.
//! * `sod-si`: the reference implementation's dimensional tube (air at 300 K, pressure
//!   ratio 10, t = 5e-4 s, CFL 0.25).
//! * `air-helium`: the same tube with air on the left and helium (γ = 5/3) on the right as
//!   two ICE materials: a two-γ Riemann problem.
//! * `water-tube`: one stiffened-gas material (water: γ = 4.4, p∞ = 6e8 Pa), 1e9 | 1e5 Pa at
//!   ρ = 1000 kg/m³, t = 1.2e-4 s, against the exact stiffened-gas Riemann solution
//!   ([`crate::exact::stiffened`]): the EOS's density-dependent energy e = c_v T + p∞/ρ.
//! * `exchange-relaxation`: a periodic box of an air/helium mixture, uniform, with different
//!   velocities and temperatures relaxing through the implicit momentum and heat exchange.
//!
//! All follow the scene conventions: the grid derives from `resolution` (cells along the 1 m
//! tube), and `end_time`, `advection_order` and `cfl` may be overridden.

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, ExchangeSpec, FaceBc, MaterialSpec, Region, Scene, Shape,
};
use mpmice_systems::eos::ideal_gas::IdealGasParams;
use mpmice_systems::eos::stiffened_gas::StiffenedGasParams;

/// c_v of air (J/(kg·K)) in the SI tubes (the reference's value).
pub const AIR_CV: f64 = 717.5;
/// c_v of helium (J/(kg·K)): R/(γ − 1) with R = 2077.1 J/(kg·K).
pub const HELIUM_CV: f64 = 3115.6;
/// The SI tube: (ρ, p) left and right (kg/m³, Pa); 300 K air on both sides.
pub const SI_TUBE: [(f64, f64); 2] = [(1.17683, 101_325.0), (0.117683, 10_132.5)];

fn base(name: &str, description: &str, resolution: usize, end_time: f64) -> Scene {
    let domain = Domain {
        lower: [0.0; 3],
        upper: [1.0, 0.0, 0.0],
        boundaries: BoundarySpec::default(),
    };
    let mut s = Scene::new(
        name,
        description,
        1,
        resolution,
        end_time,
        domain,
        vec![Effect::FluidFlow],
    );
    s.output.frames = 10;
    s
}

fn gas(name: &str, gamma: f64, cv: f64, regions: Vec<Region>) -> MaterialSpec {
    MaterialSpec {
        name: name.into(),
        density: regions.first().and_then(|r| r.density).unwrap_or(1.0),
        specific_heat: cv,
        model: None,
        eos: Some(IdealGasParams { gamma }.spec()),
        viscosity: 0.0,
        particles_per_cell: 2,
        fill: Default::default(),
        regions,
    }
}

/// A region with (ρ, u, p) given and T = p/((γ − 1) ρ c_v) set consistently.
fn state(shape: Shape, rho: f64, u: f64, p: f64, gamma: f64, cv: f64) -> Region {
    Region {
        shape,
        velocity: [u, 0.0, 0.0],
        velocity_profile: None,
        temperature: p / ((gamma - 1.0) * rho * cv),
        pressure: Some(p),
        density: Some(rho),
        volume_fraction: 1.0,
        volume_fraction_profile: None,
    }
}

fn half(left: bool, x0: f64) -> Shape {
    if left {
        Shape::Box {
            lower: [-1.0, -1.0, -1.0],
            upper: [x0, 2.0, 2.0],
        }
    } else {
        Shape::Box {
            lower: [x0, -1.0, -1.0],
            upper: [2.0, 2.0, 2.0],
        }
    }
}

fn gas_table(rho: f64, u: f64, p: f64, gamma: f64) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("rho".into(), rho.into());
    t.insert("u".into(), u.into());
    t.insert("p".into(), p.into());
    t.insert("gamma".into(), gamma.into());
    toml::Value::Table(t)
}

/// `[analysis]` of a shock tube: exact Riemann solution with these states.
fn riemann_analysis(
    x0: f64,
    left: (f64, f64, f64, f64),
    right: (f64, f64, f64, f64),
    window: Option<usize>,
) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("type".into(), "riemann".into());
    t.insert("x0".into(), x0.into());
    t.insert("left".into(), gas_table(left.0, left.1, left.2, left.3));
    t.insert(
        "right".into(),
        gas_table(right.0, right.1, right.2, right.3),
    );
    if let Some(w) = window {
        t.insert("interface_cells".into(), (w as i64).into());
    }
    t
}

/// The classical Sod tube (non-dimensional), γ = 1.4, t = 0.2.
pub fn sod() -> Scene {
    let (gamma, cv, x0) = (1.4, 2.5, 0.5);
    let mut s = base(
        "sod",
        "Sod shock tube (1,0,1)|(0.125,0,0.1), γ = 1.4, exact Riemann solution",
        100,
        0.2,
    );
    s.reference_pressure = 1.0;
    s.materials = vec![gas(
        "gas",
        gamma,
        cv,
        vec![
            state(half(true, x0), 1.0, 0.0, 1.0, gamma, cv),
            state(half(false, x0), 0.125, 0.0, 0.1, gamma, cv),
        ],
    )];
    s.analysis = riemann_analysis(x0, (1.0, 0.0, 1.0, gamma), (0.125, 0.0, 0.1, gamma), None);
    s
}

/// Width and height of the reference's dimensional tube (m): one cell across.
const SI_TUBE_WIDTH: f64 = 1e-3;

/// The reference's dimensional Sod tube: air at 300 K, 1 atm | 0.1 atm, t = 5e-4 s, CFL 0.25
/// over all axes of its 1 m × 1 mm × 1 mm tube (`cfl_all_axes`).
pub fn sod_si() -> Scene {
    let (gamma, x0) = (1.4, 0.5);
    let [(rl, pl), (rr, pr)] = SI_TUBE;
    let mut s = base(
        "sod-si",
        "dimensional Sod tube of the reference (air, 300 K, p ratio 10; its 1 mm cross-section and CFL rule)",
        100,
        5e-4,
    );
    s.cfl = 0.25;
    // The reference's tube is a 3D grid of N×1×1 cells, 1 m × 1 mm × 1 mm, whose CFL runs over
    // all three axes, so its Δt is set by the 1 mm cells across (a fixed ≈ 690 steps at every
    // N ≤ 1000): the same cross-section and rule give the same steps.
    s.domain.upper = [1.0, SI_TUBE_WIDTH, SI_TUBE_WIDTH];
    s.cfl_all_axes = true;
    s.materials = vec![gas(
        "air",
        gamma,
        AIR_CV,
        vec![
            state(half(true, x0), rl, 0.0, pl, gamma, AIR_CV),
            state(half(false, x0), rr, 0.0, pr, gamma, AIR_CV),
        ],
    )];
    s.analysis = riemann_analysis(x0, (rl, 0.0, pl, gamma), (rr, 0.0, pr, gamma), None);
    s
}

/// The SI tube with air (γ = 1.4) left and helium (γ = 5/3) right, as two materials.
pub fn air_helium() -> Scene {
    let (ga, gh, x0) = (1.4, 5.0 / 3.0, 0.5);
    let [(rl, pl), (rr, pr)] = SI_TUBE;
    let mut s = base(
        "air-helium",
        "two-material shock tube: air | helium, exact two-γ Riemann solution",
        100,
        5e-4,
    );
    s.cfl = 0.25;
    s.materials = vec![
        gas(
            "air",
            ga,
            AIR_CV,
            vec![state(half(true, x0), rl, 0.0, pl, ga, AIR_CV)],
        ),
        gas(
            "helium",
            gh,
            HELIUM_CV,
            vec![state(half(false, x0), rr, 0.0, pr, gh, HELIUM_CV)],
        ),
    ];
    s.analysis = riemann_analysis(x0, (rl, 0.0, pl, ga), (rr, 0.0, pr, gh), Some(3));
    s
}

/// A one-gas non-dimensional tube on [lower, upper] (`resolution` cells over its length),
/// with (ρ, u, p) left and right of x0, c_v = 1/(γ − 1) so that T = p/ρ, and the exact
/// Riemann analysis.
fn ideal_tube(
    name: &str,
    description: &str,
    span: (f64, f64, f64),
    left: (f64, f64, f64),
    right: (f64, f64, f64),
    gamma: f64,
    end_time: f64,
) -> Scene {
    let (lower, x0, upper) = span;
    let cv = 1.0 / (gamma - 1.0);
    let mut s = base(name, description, 100, end_time);
    s.domain.lower = [lower, 0.0, 0.0];
    s.domain.upper = [upper, 0.0, 0.0];
    s.reference_length = upper - lower;
    s.reference_pressure = left.2;
    let side = |is_left: bool| Shape::Box {
        lower: if is_left {
            [lower - 1.0, -1.0, -1.0]
        } else {
            [x0, -1.0, -1.0]
        },
        upper: if is_left {
            [x0, 2.0, 2.0]
        } else {
            [upper + 1.0, 2.0, 2.0]
        },
    };
    s.materials = vec![gas(
        "gas",
        gamma,
        cv,
        vec![
            state(side(true), left.0, left.1, left.2, gamma, cv),
            state(side(false), right.0, right.1, right.2, gamma, cv),
        ],
    )];
    s.analysis = riemann_analysis(
        x0,
        (left.0, left.1, left.2, gamma),
        (right.0, right.1, right.2, gamma),
        None,
    );
    s
}

/// Hard case: Toro's 1-2-3 problem, two gases moving apart at ∓2 (≈ 2.7 sound speeds),
/// (ρ, p) = (1, 0.4), γ = 1.4, t = 0.15 on [0, 1], outflow (zero-gradient) ends; the centre
/// is near vacuum (ρ* = 0.0219, p* = 0.00189, T* = 0.0865 against 0.4 outside).
pub fn vacuum_tube() -> Scene {
    let mut s = ideal_tube(
        "vacuum-tube",
        "near-vacuum double rarefaction (Toro 1-2-3: ρ = 1, p = 0.4, u = ∓2, γ = 1.4)",
        (0.0, 0.5, 1.0),
        (1.0, -2.0, 0.4),
        (1.0, 2.0, 0.4),
        1.4,
        0.15,
    );
    s.domain.boundaries.x_lower = FaceBc::ZeroGradient;
    s.domain.boundaries.x_upper = FaceBc::ZeroGradient;
    s.analysis.insert("centre".into(), true.into());
    s.watch_invariants = true;
    s
}

/// Pressure of the cold gas of `wall-shock` (its sound speed is 0.012 of the inflow speed).
pub const WALL_SHOCK_PRESSURE: f64 = 1e-4;

/// Hard case: cold gas (ρ = 1, p = 1e-4, u = 1, γ = 1.4) on [0, 1] driven into a reflecting
/// (symmetry) wall at x = 1, zero-gradient inflow at x = 0, t = 2. Exact: the symmetric
/// Riemann problem u = ±1 about x0 = 1 (reflected shock at speed 0.2, ρ* = 6, p* = 1.2).
/// The face pressures carry the compressive artificial viscosity with C_q = (γ + 1)/2, the
/// strong-shock value; `--set artificial_viscosity=0` runs without it.
pub fn wall_shock() -> Scene {
    let (gamma, p0) = (1.4, WALL_SHOCK_PRESSURE);
    let mut s = ideal_tube(
        "wall-shock",
        "cold gas driven into a reflecting wall (Noh-type, u = 1, p = 1e-4): the wall layer",
        (0.0, 1.0, 1.0),
        (1.0, 1.0, p0),
        (1.0, -1.0, p0),
        gamma,
        2.0,
    );
    // one region fills the tube (x0 is the wall); the second, beyond it, is empty
    s.materials[0].regions.truncate(1);
    s.domain.boundaries.x_lower = FaceBc::ZeroGradient;
    s.artificial_viscosity = 0.5 * (gamma + 1.0);
    s.analysis.insert("wall_tolerance".into(), 0.02.into());
    s.watch_invariants = true;
    s
}

/// Hard case: LeBlanc's shock tube, γ = 5/3, (ρ, e) = (1, 0.1) | (1e-3, 1e-7), u = 0, x0 = 3
/// on [0, 9], t = 6 (pressure ratio 1e9, density ratio 1e3; exact shock at x = 7.975).
pub fn leblanc() -> Scene {
    let gamma = 5.0 / 3.0;
    let p = |rho: f64, e: f64| (gamma - 1.0) * rho * e;
    let mut s = ideal_tube(
        "leblanc",
        "LeBlanc's tube: pressure ratio 1e9, density ratio 1e3, γ = 5/3, t = 6",
        (0.0, 3.0, 9.0),
        (1.0, 0.0, p(1.0, 0.1)),
        (1e-3, 0.0, p(1e-3, 1e-7)),
        gamma,
        6.0,
    );
    s.watch_invariants = true;
    s
}

/// c_v of the water tube (J/(kg·K)).
pub const WATER_CV: f64 = 1816.0;

/// The water shock tube: stiffened gas γ = 4.4, p∞ = 6e8 Pa, (ρ, p) = (1000, 1e9) | (1000,
/// 1e5), t = 1.2e-4 s (the shock, ≈ 2 km/s, and the rarefaction head stay inside the 1 m
/// tube), CFL 0.25.
pub fn water_tube() -> Scene {
    let (gamma, p_inf, x0, rho) = (4.4, 6e8, 0.5, 1000.0);
    let (pl, pr) = (1e9, 1e5);
    let mut s = base(
        "water-tube",
        "stiffened-gas water tube 1e9 | 1e5 Pa (γ = 4.4, p∞ = 6e8), exact stiffened-gas Riemann solution",
        100,
        1.2e-4,
    );
    s.cfl = 0.25;
    s.reference_pressure = pr;
    let region = |left: bool, p: f64| Region {
        temperature: (p + p_inf) / ((gamma - 1.0) * rho * WATER_CV),
        ..state(half(left, x0), rho, 0.0, p, gamma, WATER_CV)
    };
    s.materials = vec![MaterialSpec {
        eos: Some(StiffenedGasParams { gamma, p_inf }.spec()),
        ..gas(
            "water",
            gamma,
            WATER_CV,
            vec![region(true, pl), region(false, pr)],
        )
    }];
    let mut a = riemann_analysis(x0, (rho, 0.0, pl, gamma), (rho, 0.0, pr, gamma), None);
    for side in ["left", "right"] {
        if let Some(toml::Value::Table(t)) = a.get_mut(side) {
            t.insert("p_inf".into(), p_inf.into());
        }
    }
    s.analysis = a;
    s
}

/// One gas of a uniform mixture box: name, γ, c_v, velocity along x, temperature, θ.
type MixtureGas = (&'static str, f64, f64, f64, f64, f64);

/// A periodic 1D box (8 cells, 1 ms) in which every cell holds every gas of `gases` at a
/// common 1 atm, relaxing by momentum exchange `momentum` and heat exchange `heat` (one
/// coefficient per pair, or one for all).
fn mixture_box(
    name: &str,
    description: &str,
    gases: &[MixtureGas],
    momentum: Vec<f64>,
    heat: Vec<f64>,
) -> Scene {
    let mut s = base(name, description, 8, 1e-3);
    s.effects = vec![
        Effect::FluidFlow,
        Effect::MomentumExchange,
        Effect::HeatExchange,
    ];
    s.domain.boundaries = BoundarySpec {
        x_lower: FaceBc::Periodic,
        x_upper: FaceBc::Periodic,
        ..BoundarySpec::default()
    };
    let p = 101_325.0;
    s.materials = gases
        .iter()
        .map(|&(gas_name, gamma, cv, u, temp, theta)| {
            let region = Region {
                shape: Shape::Everywhere,
                velocity: [u, 0.0, 0.0],
                velocity_profile: None,
                temperature: temp,
                pressure: Some(p),
                density: None,
                volume_fraction: theta,
                volume_fraction_profile: None,
            };
            MaterialSpec {
                density: p / ((gamma - 1.0) * cv * temp),
                ..gas(gas_name, gamma, cv, vec![region])
            }
        })
        .collect();
    s.exchange = ExchangeSpec { momentum, heat };
    s.output.frames = 0;
    s
}

/// A uniform, periodic air/helium mixture (θ = ½ each, 1 atm) with u = (+10, −5) m/s and
/// T = (300, 500) K relaxing through momentum exchange K and heat exchange H.
pub fn exchange_relaxation() -> Scene {
    let mut s = mixture_box(
        "exchange-relaxation",
        "uniform air/helium mixture relaxing by implicit momentum and heat exchange (exact discrete decay)",
        &[
            ("air", 1.4, AIR_CV, 10.0, 300.0, 0.5),
            ("helium", 5.0 / 3.0, HELIUM_CV, -5.0, 500.0, 0.5),
        ],
        vec![1e3],
        vec![1e6],
    );
    s.analysis = [("type".to_string(), toml::Value::from("exchange_relaxation"))]
        .into_iter()
        .collect();
    s
}

/// c_v of argon (J/(kg·K)).
pub const ARGON_CV: f64 = 312.2;

/// Hard case (validation.md §3.9): three gases in every cell of a periodic box (air 300 K
/// at 10 m/s, helium 500 K at −5 m/s, argon 200 K at 0), θ = 0.5, 0.3, 0.2 at a common
/// 1 atm, relaxing by stiff momentum (K = 1e9) and heat (H = 1e9) exchange among all pairs;
/// the invariant watch holds every step to validation.md §3.0.
pub fn three_gases() -> Scene {
    let mut s = mixture_box(
        "three-gases",
        "three gases in every cell relaxing by stiff momentum and heat exchange among all pairs",
        &[
            ("air", 1.4, AIR_CV, 10.0, 300.0, 0.5),
            ("helium", 5.0 / 3.0, HELIUM_CV, -5.0, 500.0, 0.3),
            ("argon", 5.0 / 3.0, ARGON_CV, 0.0, 200.0, 0.2),
        ],
        vec![1e9; 3],
        vec![1e9; 3],
    );
    s.watch_invariants = true;
    s.analysis = [("type".to_string(), toml::Value::from("coupled_health"))]
        .into_iter()
        .collect();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenes_validate_and_states_are_consistent() {
        for s in [
            sod(),
            sod_si(),
            air_helium(),
            water_tube(),
            exchange_relaxation(),
            vacuum_tube(),
            wall_shock(),
            leblanc(),
        ] {
            s.validate().unwrap_or_else(|e| panic!("{}: {e}", s.name));
            let back = Scene::from_toml(&s.to_toml()).unwrap();
            assert_eq!(back, s);
            for res in ["resolution=400", "advection_order=1", "end_time=1e-4"] {
                s.with_overrides(&[res.to_string()])
                    .unwrap()
                    .validate()
                    .unwrap();
            }
        }
        // The SI tube is 300 K air with c_v = 717.5, γ = 1.4.
        let s = sod_si();
        for r in &s.materials[0].regions {
            assert!((r.temperature - 300.0).abs() < 1e-3, "{}", r.temperature);
        }
        assert_eq!(s.grid().cells[0], 100);
        assert_eq!(
            sod()
                .with_overrides(&["resolution=800".into()])
                .unwrap()
                .grid()
                .cells[0],
            800
        );
    }
}
