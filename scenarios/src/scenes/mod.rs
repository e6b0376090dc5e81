//! Built-in scene constructors, one module per area.

pub mod mpm;
