//! # mpmice-scenarios
//!
//! Built-in scenes, analysis against exact solutions, the run driver and the `mpmice`
//! command line.
//!
//! * [`builtin`]: the scene registry (`mpmice list`).
//! * [`scenes`]: scene constructors.
//! * [`analysis`]: accuracy metrics against exact solutions.
//! * [`runner`]: the run loop, output, `summary.json`.
//! * [`study`]: accuracy against cost over resolutions.
//! * [`signals`]: SIGINT/SIGTERM stop a run cleanly.
//! * [`cli`]: the command line.
#![warn(missing_docs)]

pub mod analysis;
pub mod builtin;
pub mod cli;
pub mod distributed;
pub mod exact;
pub mod invariants;
pub mod memory;
pub mod output;
pub mod plot;
pub mod runner;
pub mod scenes;
pub mod signals;
pub mod study;
pub mod watch;
