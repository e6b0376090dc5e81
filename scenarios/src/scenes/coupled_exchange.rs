//! Built-in uniform MPM–ICE exchange boxes (validation.md §2C): a dilute steel (θ_s = 0.4 of
//! every cell, particles on the whole lattice) mixed with air in a 1D box closed by symmetry
//! planes, where only the cell-centred exchange of step 10 acts.
//!
//! * `solid-gas-heat-exchange` (F4): T_s = 400 K, T_g = 300 K, at rest, heat exchange H. The
//!   gap T_s − T_g must shrink by exactly 1/(1 + λΔt) per step, λ = H(θ_g/(ρ_s c_s) +
//!   θ_s/(ρ_g c_g)), with the solid's temperature read from its particles, and Σ m c_v T
//!   (particles + gas) must be conserved.
//! * `solid-gas-drag` (F5): u_s = +10 m/s, u_g = −5 m/s, momentum exchange K. The gap
//!   u_s − u_g must shrink by 1/(1 + λΔt), λ = K(θ_g v_s + θ_s v_g), the solid's velocity read
//!   from its particles, with each cell's momentum conserved. The symmetry planes stop both
//!   materials at the ends; the analysis reads a window of cells in the middle that no
//!   signal from the ends reaches in the run (it checks that the window stays uniform).
//! * `solid-translation` (F3): a dense steel block and the air around it translating together
//!   through an inflow/outflow tube; nothing may change but the block's position.
//! * `adiabatic-piston` (F1): an air column compressed slowly by a heavy steel piston, against
//!   the isentrope.

use super::coupled::{AIR, steel};
use super::ice::{P_ATM, ideal_gas, region};
use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{
    BoundarySpec, Domain, ExchangeSpec, FaceBc, Scene, Shape, ShapeFunction,
};

/// Solid volume fraction of the uniform boxes.
pub const SOLID_FRACTION: f64 = 0.4;

/// Specific heat of the boxes' steel (J/(kg·K)).
pub const STEEL_CV: f64 = 460.0;

/// The uniform box: dilute steel (θ_s = [`SOLID_FRACTION`], velocity `u_s`, temperature
/// `t_s`) and air (1 atm, `u_g`, `t_g`) filling every cell of [0, 1] m, symmetry at both
/// ends.
#[allow(clippy::too_many_arguments)]
fn uniform_box(
    name: &str,
    description: &str,
    resolution: usize,
    end_time: f64,
    effects: Vec<Effect>,
    (u_s, t_s): (f64, f64),
    (u_g, t_g): (f64, f64),
) -> Scene {
    let mut s = Scene::new(
        name,
        description,
        1,
        resolution,
        end_time,
        Domain {
            lower: [0.0; 3],
            upper: [1.0, 0.0, 0.0],
            boundaries: BoundarySpec::default(),
        },
        effects,
    );
    s.shape_function = ShapeFunction::Gimp;
    s.cfl = 0.25;
    s.reference_pressure = P_ATM;
    let mut solid_region = region(Shape::Everywhere);
    solid_region.volume_fraction = SOLID_FRACTION;
    solid_region.velocity = [u_s, 0.0, 0.0];
    solid_region.temperature = t_s;
    let mut solid = steel(vec![solid_region]);
    solid.specific_heat = STEEL_CV;
    let (gamma, cv, _) = AIR;
    let mut air_region = region(Shape::Everywhere);
    air_region.velocity = [u_g, 0.0, 0.0];
    air_region.temperature = t_g;
    air_region.pressure = Some(P_ATM);
    s.materials = vec![solid, ideal_gas("air", gamma, cv, vec![air_region])];
    s.output.frames = 0;
    s
}

/// `solid-gas-heat-exchange` (F4): see the module doc. H = 3e7 W/(m³·K) (λΔt ≈ 0.05 at the
/// default 16 cells), 50-odd steps.
pub fn solid_gas_heat_exchange() -> Scene {
    let mut s = uniform_box(
        "solid-gas-heat-exchange",
        "uniform dilute steel/air box relaxing by solid–gas heat exchange through the particles, exact discrete decay",
        16,
        2.0e-4,
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::HeatExchange,
        ],
        (0.0, 400.0),
        (0.0, 300.0),
    );
    s.exchange = ExchangeSpec {
        momentum: Vec::new(),
        heat: vec![3.0e7],
    };
    s.analysis = toml::toml! {
        type = "solid_gas_relaxation"
        solid = 0
        gas = 1
    };
    s
}

/// `solid-gas-drag` (F5): see the module doc. K = 1e5 kg/(m³·s) (λΔt ≈ 0.015 at the default
/// 256 cells), 12-odd steps; the window is the middle 16 cells.
pub fn solid_gas_drag() -> Scene {
    let mut s = uniform_box(
        "solid-gas-drag",
        "uniform dilute steel/air box, u_s ≠ u_g relaxing by momentum exchange through the particles, exact discrete decay",
        256,
        5.0e-6,
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
        ],
        (10.0, 300.0),
        (-5.0, 300.0),
    );
    s.exchange = ExchangeSpec {
        momentum: vec![1.0e5],
        heat: Vec::new(),
    };
    s.analysis = toml::toml! {
        type = "solid_gas_relaxation"
        solid = 0
        gas = 1
        window = [0.46875, 0.53125]
    };
    s
}

/// Velocity of `solid-translation` (m/s).
pub const TRANSLATION_SPEED: f64 = 100.0;

/// `solid-translation` (F3): a dense steel block (x in [0.25, 0.5] m) and the air around it,
/// all at u₀ = 100 m/s, 1 atm and 300 K, on [0, 1] m; air flows in at x = 0 (u₀, 1 atm,
/// 300 K) and out at x = 1 (zero gradient); momentum exchange K = 1e15. Everything must keep
/// moving at u₀ with the pressure uniform while the block translates by u₀t (two cells at the
/// default 64 cells).
pub fn solid_translation() -> Scene {
    let u0 = TRANSLATION_SPEED;
    let inflow = FaceBc::Dirichlet {
        pressure: Some(P_ATM),
        velocity: Some([u0, 0.0, 0.0]),
        temperature: Some(300.0),
        density: None,
    };
    let mut s = Scene::new(
        "solid-translation",
        "steel block and air translating together at 100 m/s through an inflow/outflow tube (uniform u, p, exact translation)",
        1,
        64,
        2.0 / 64.0 / u0,
        Domain {
            lower: [0.0; 3],
            upper: [1.0, 0.0, 0.0],
            boundaries: BoundarySpec {
                x_lower: inflow,
                x_upper: FaceBc::ZeroGradient,
                ..BoundarySpec::default()
            },
        },
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
        ],
    );
    s.shape_function = ShapeFunction::Gimp;
    s.cfl = 0.25;
    s.reference_pressure = P_ATM;
    let block = Shape::Box {
        lower: [0.25, 0.0, 0.0],
        upper: [0.5, 0.0, 0.0],
    };
    let mut solid_region = region(block.clone());
    solid_region.velocity = [u0, 0.0, 0.0];
    let mut solid = steel(vec![solid_region]);
    solid.specific_heat = STEEL_CV;
    let (gamma, cv, _) = AIR;
    let mut air_region = region(Shape::Everywhere);
    air_region.velocity = [u0, 0.0, 0.0];
    air_region.pressure = Some(P_ATM);
    s.materials = vec![solid, ideal_gas("air", gamma, cv, vec![air_region])];
    s.exchange = ExchangeSpec {
        momentum: vec![1e15],
        heat: Vec::new(),
    };
    s.output.frames = 0;
    s.analysis = toml::toml! {
        type = "uniform_translation"
        velocity = [100.0, 0.0, 0.0]
        solid = 0
    };
    s
}

/// `adiabatic-piston` (F1): a closed column of air (x in [0, 0.5] m, 1 atm, 300 K) behind a
/// heavy steel piston ([0.5, 0.6] m, 890 kg/m², at rest), driven by air at 3 atm on its other
/// side, held at 3 atm at x = 1 m. The piston accelerates at ~225 m/s² and compresses the
/// column slowly compared with its acoustic time (1.4 ms), so the column must follow the
/// isentrope: p = p₀(V₀/V)^γ, T = T₀(V₀/V)^(γ−1) (V: the column air's volume, L = V/A).
/// Momentum exchange K = 1e15, no heat exchange; 20 ms (about 8 % compression).
pub fn adiabatic_piston() -> Scene {
    let drive = 3.0 * P_ATM;
    let far = FaceBc::Dirichlet {
        pressure: Some(drive),
        velocity: None,
        temperature: Some(300.0),
        density: None,
    };
    let mut s = Scene::new(
        "adiabatic-piston",
        "air column compressed by a heavy steel piston driven by 3 atm, against the isentrope p₀(L₀/L)^γ, T₀(L₀/L)^(γ−1)",
        1,
        64,
        2.0e-2,
        Domain {
            lower: [0.0; 3],
            upper: [1.0, 0.0, 0.0],
            boundaries: BoundarySpec {
                x_upper: far,
                ..BoundarySpec::default()
            },
        },
        vec![
            Effect::SolidMechanics,
            Effect::FluidFlow,
            Effect::MomentumExchange,
        ],
    );
    s.shape_function = ShapeFunction::Gimp;
    s.cfl = 0.25;
    s.reference_pressure = P_ATM;
    let piston = Shape::Box {
        lower: [0.5, 0.0, 0.0],
        upper: [0.6, 0.0, 0.0],
    };
    let mut solid = steel(vec![region(piston)]);
    solid.specific_heat = STEEL_CV;
    let (gamma, cv, _) = AIR;
    let mut column = region(Shape::Box {
        lower: [0.0; 3],
        upper: [0.5, 0.0, 0.0],
    });
    column.pressure = Some(P_ATM);
    let mut outside = region(Shape::Box {
        lower: [0.6, 0.0, 0.0],
        upper: [1.0, 0.0, 0.0],
    });
    outside.pressure = Some(drive);
    s.materials = vec![
        solid,
        ideal_gas("column air", gamma, cv, vec![column]),
        ideal_gas("driving air", gamma, cv, vec![outside]),
    ];
    s.exchange = ExchangeSpec {
        momentum: vec![1e15; 3],
        heat: Vec::new(),
    };
    s.output.frames = 0;
    s.analysis = toml::toml! {
        type = "adiabatic_compression"
        gas = 1
        gamma = 1.4
        solid = 0
    };
    s
}
