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
    vec![]
}

/// Look a built-in scene up by name.
pub fn find(name: &str) -> Option<Builtin> {
    all().into_iter().find(|b| b.name == name)
}
