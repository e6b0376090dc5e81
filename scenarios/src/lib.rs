//! # mpmice-scenarios
//!
//! Built-in scenes, analysis against exact solutions, and the `mpmice` command line.
#![warn(missing_docs)]

pub mod analysis;
pub mod builtin;
pub mod scenes;
