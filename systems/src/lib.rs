//! # mpmice-systems
//!
//! The physics of the MPM-ICE timestep as bevy_ecs systems, plus the scene → simulation
//! setup.
//!
//! * [`models`]: constitutive models of solids (the paper's step 7, evaluated at the end of
//!   step 13: update stress last) and how to plug one in.
//! * [`pointwise_stress`]: how a stress law evaluated at one particle joins the particle
//!   update (shared by [`models`] and [`mpm`]).
//! * [`mpm`]: the material point method (steps 1, 8 and 13; Eqs. 5–8 all in step 1 without fluids).
//! * [`eos`]: equations of state of fluids and solids, shared by [`ice`], [`models`] and [`coupling`].
//! * [`law_params`]: a material law's parameter table: typed parsing and errors naming the
//!   parameter.
//! * [`ice`]: the multi-material ICE method (steps 2–12).
//! * [`coupling`]: the MPM–ICE coupling (node ↔ cell ↔ particle transfers of steps 1, 7, 8
//!   and 10; the equilibration's EOS table of fluids and solids).
//! * [`core`]: time step and clock.
//! * [`setup`]: building a simulation from a scene; [`seeding`]: what a solid's regions fill
//!   of a particle-lattice sub-cell (centre rule or clipped).
#![warn(missing_docs)]

pub mod core;
pub mod coupling;
pub mod eos;
pub mod ice;
pub mod law_params;
pub mod models;
pub mod mpm;
pub mod pointwise_stress;
pub mod seeding;
pub mod setup;
