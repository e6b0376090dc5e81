//! Constructors of the built-in scenes, one module per area.

pub mod coupled;
pub mod coupled_exchange;
pub mod hard_cases;
pub mod ice;
pub mod mpm;
pub mod rayleigh;
pub mod shock_tubes;
