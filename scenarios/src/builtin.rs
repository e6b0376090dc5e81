//! The registry of built-in scenes, selected by name on the command line.

use mpmice_engine::scene::Scene;

/// A built-in scene.
#[derive(Clone, Copy)]
pub struct Builtin {
    /// Name used on the command line.
    pub name: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// Builds the scene with its default parameters.
    pub make: fn() -> Scene,
}

/// All built-in scenes, in listing order.
pub fn all() -> Vec<Builtin> {
    vec![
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
    ]
}

/// Look a built-in scene up by name.
pub fn find(name: &str) -> Option<Builtin> {
    all().into_iter().find(|b| b.name == name)
}
