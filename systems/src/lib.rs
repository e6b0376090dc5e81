//! # mpmice-systems
//!
//! The physics of the MPM-ICE timestep as bevy_ecs systems, plus the scene → simulation
//! setup.
//!
//! * [`models`]: constitutive models of solids (step 7) and how to plug one in.
//! * [`mpm`]: the material point method (steps 1, 7, 8, 13).
//! * [`ice`]: the multi-material ICE method (steps 2–12).
//! * [`core`]: time step and clock.
//! * [`setup`]: building a simulation from a scene.
#![warn(missing_docs)]

pub mod core;
pub mod ice;
pub mod models;
pub mod mpm;
pub mod setup;
