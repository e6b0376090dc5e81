//! The registry of built-in scenes (`mpmice run <name>`).

use crate::scenes;
use mpmice_engine::scene::Scene;

/// A named built-in scene.
#[derive(Clone, Copy)]
pub struct Builtin {
    /// Name used on the command line.
    pub name: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// Constructor of the scene at its default settings.
    pub make: fn() -> Scene,
}

/// All built-in scenes.
pub fn all() -> Vec<Builtin> {
    vec![
        Builtin {
            name: "cylinder",
            description: "the paper's pressurized thick steel cylinder in air (MPM–ICE), Lamé solution",
            make: scenes::coupled::cylinder,
        },
        Builtin {
            name: "steel-disk-in-air",
            description: "hard-case: steel disk at rest in air (density ratio 7500), must stay at rest",
            make: scenes::coupled::steel_disk_in_air,
        },
        Builtin {
            name: "disk-leaving-cells",
            description: "hard-case: steel disk crossing its cells at 50 m/s in air (θ_s → 0 in the cells it leaves)",
            make: scenes::hard_cases::disk_leaving_cells,
        },
        Builtin {
            name: "disk-in-tension",
            description: "hard-case: steel disk stretched in air (a solid in tension inside gas)",
            make: scenes::hard_cases::disk_in_tension,
        },
        Builtin {
            name: "stiff-exchange",
            description: "hard-case: steel/air drag box with K = 1e18 (KΔt ~ 1e12), exact discrete decay",
            make: scenes::hard_cases::stiff_exchange,
        },
        Builtin {
            name: "two-gas-interface",
            description: "hard-case: air | helium at a pressure ratio of 1e5 across the material interface, exact two-γ solution",
            make: scenes::hard_cases::two_gas_interface,
        },
        Builtin {
            name: "three-gases",
            description: "hard-case: three gases in every cell relaxing by stiff momentum and heat exchange among all pairs",
            make: scenes::shock_tubes::three_gases,
        },
        Builtin {
            name: "solid-gas-heat-exchange",
            description: "uniform dilute steel/air box relaxing by solid–gas heat exchange through the particles, exact discrete decay",
            make: scenes::coupled_exchange::solid_gas_heat_exchange,
        },
        Builtin {
            name: "solid-gas-drag",
            description: "uniform dilute steel/air box, u_s ≠ u_g relaxing by momentum exchange through the particles, exact discrete decay",
            make: scenes::coupled_exchange::solid_gas_drag,
        },
        Builtin {
            name: "solid-translation",
            description: "steel block and air translating together at 100 m/s through an inflow/outflow tube (uniform u, p, exact translation)",
            make: scenes::coupled_exchange::solid_translation,
        },
        Builtin {
            name: "adiabatic-piston",
            description: "air column compressed by a heavy steel piston driven by 3 atm, against the isentrope p₀(L₀/L)^γ, T₀(L₀/L)^(γ−1)",
            make: scenes::coupled_exchange::adiabatic_piston,
        },
        Builtin {
            name: "rayleigh-plate",
            description: "Stokes' first problem driven by a steel MPM plate at 10 m/s under air (periodic x), no-slip by exchange only, exact erfc profile",
            make: scenes::rayleigh::rayleigh_plate,
        },
        Builtin {
            name: "vibrating-bar",
            description: "1D fixed-free elastic bar, exact solution",
            make: scenes::mpm::vibrating_bar,
        },
        Builtin {
            name: "colliding-disks",
            description: "Sulsky's colliding elastic disks",
            make: scenes::mpm::colliding_disks,
        },
        Builtin {
            name: "elastic-drop",
            description: "soft neo-Hookean block dropped on a floor",
            make: scenes::mpm::elastic_drop,
        },
        Builtin {
            name: "bench-block",
            description: "MPM throughput benchmark block (n² particles)",
            make: scenes::mpm::bench_block,
        },
        Builtin {
            name: "bench-block-3d",
            description: "MPM throughput benchmark block in 3D (n³ particles)",
            make: scenes::mpm::bench_block_3d,
        },
        Builtin {
            name: "cylinder-mpm",
            description: "MPM twin of the paper's pressurised thick steel cylinder (quarter, plane strain), Lamé solution",
            make: scenes::mpm::cylinder_mpm,
        },
        Builtin {
            name: "sod",
            description: "Sod shock tube (non-dimensional), exact Riemann solution",
            make: crate::scenes::shock_tubes::sod,
        },
        Builtin {
            name: "sod-si",
            description: "the reference's dimensional Sod tube (air, 300 K), exact Riemann solution",
            make: crate::scenes::shock_tubes::sod_si,
        },
        Builtin {
            name: "water-tube",
            description: "ICE: stiffened-gas water shock tube 1e9 | 1e5 Pa vs the exact solution",
            make: crate::scenes::shock_tubes::water_tube,
        },
        Builtin {
            name: "air-helium",
            description: "two-material air | helium shock tube, exact two-γ Riemann solution",
            make: crate::scenes::shock_tubes::air_helium,
        },
        Builtin {
            name: "vacuum-tube",
            description: "hard-case: near-vacuum double rarefaction (Toro 1-2-3, u = ∓2), exact Riemann solution",
            make: crate::scenes::shock_tubes::vacuum_tube,
        },
        Builtin {
            name: "wall-shock",
            description: "hard-case: cold gas driven into a reflecting wall (Noh-type), the wall layer against the exact reflected shock",
            make: crate::scenes::shock_tubes::wall_shock,
        },
        Builtin {
            name: "leblanc",
            description: "hard-case: LeBlanc's tube (pressure ratio 1e9, density ratio 1e3), shock position against the exact solution",
            make: crate::scenes::shock_tubes::leblanc,
        },
        Builtin {
            name: "exchange-relaxation",
            description: "uniform two-gas box relaxing by implicit momentum/heat exchange, exact discrete decay",
            make: crate::scenes::shock_tubes::exchange_relaxation,
        },
        Builtin {
            name: "advect",
            description: "ICE: smooth bump advected once around a periodic box",
            make: crate::scenes::ice::advect,
        },
        Builtin {
            name: "hydrostatic",
            description: "ICE: isothermal gas column at rest under gravity",
            make: crate::scenes::ice::hydrostatic,
        },
        Builtin {
            name: "bench-gas",
            description: "ICE: two-gas 2D throughput benchmark (resolution = n)",
            make: crate::scenes::ice::bench_gas,
        },
        Builtin {
            name: "bench-gas-3d",
            description: "ICE: two-gas 3D throughput benchmark (resolution = n)",
            make: crate::scenes::ice::bench_gas_3d,
        },
    ]
}

/// Look a built-in scene up by name.
pub fn find(name: &str) -> Option<Builtin> {
    all().into_iter().find(|b| b.name == name)
}
