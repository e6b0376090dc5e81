//! Constructors of the built-in scenes.

pub mod shock_tubes;
