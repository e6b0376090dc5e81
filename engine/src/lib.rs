//! # mpmice-engine
//!
//! The data model and the scheduling skeleton of the MPM-ICE method (Guilkey, Harman, Xia,
//! Kashiwa, McMurtry: "An Eulerian-Lagrangian approach for large deformation fluid structure
//! interaction problems, Part 1"). It holds no physics: the physics systems live in
//! `mpmice-systems`.
//!
//! * [`grid`]: the common grid (cells for ICE, corner nodes for MPM, one ghost layer).
//! * [`components`]: structure-of-arrays components of a material entity.
//! * [`effects`]: the effects a scene declares.
//! * [`schedule`]: the 13 step sets in a fixed chain and the [`schedule::SimBuilder`].
//! * [`resources`]: grid, clock, physics constants, boundary conditions, run status.
//! * [`scene`]: the scene schema, overrides and validation.
//! * [`sim`]: a built simulation and its step loop.
//! * [`par`]: deterministic parallel helpers.
//! * [`io`]: VTK output and checkpoints.
#![warn(missing_docs)]

pub mod components;
pub mod cpu;
pub mod dist;
pub mod effects;
pub mod error;
pub mod grid;
pub mod io;
pub mod par;
pub mod resources;
pub mod scene;
pub mod schedule;
pub mod sim;

pub use glam::{DMat3, DVec3};
