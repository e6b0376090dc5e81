//! Constructors of the built-in scenes.

pub mod ice;
pub mod shock_tubes;
