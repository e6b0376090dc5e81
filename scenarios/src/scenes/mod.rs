//! Constructors of the built-in scenes.
pub mod ice;
