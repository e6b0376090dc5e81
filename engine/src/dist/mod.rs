//! Distributed runs: a scene on N ranks, each owning a block of the grid, giving bitwise the
//! 1-rank result. [`decomp`] cuts the grid into blocks; [`comm`] carries the messages; the
//! exchange systems of the physics crate fill the ghost cells of rank faces from the
//! neighbour that owns them, at the points of the step where a later system reads them.

pub mod comm;
pub mod decomp;
#[cfg(feature = "mpi")]
pub mod mpi;

pub use comm::{Comm, SelfComm, Tag, ThreadComm};
pub use decomp::{Block, Decomposition, balanced_ranks};

use bevy_ecs::prelude::Resource;
use std::sync::Arc;

/// The rank a simulation runs as, and how to reach the others: present only in a world of a
/// distributed run with more than one rank (a 1-rank run has no `Rank` and schedules no
/// exchange system).
#[derive(Resource, Clone)]
pub struct Rank {
    /// The communicator.
    pub comm: Arc<dyn Comm>,
    /// The decomposition every rank shares.
    pub decomposition: Decomposition,
    /// Neighbour rank across each block face (x−, x+, y−, y+, z−, z+).
    pub neighbors: [Option<usize>; 6],
}

impl Rank {
    /// This rank's place in `decomposition`, reached through `comm`.
    pub fn new(comm: Arc<dyn Comm>, decomposition: Decomposition) -> Self {
        let r = comm.rank();
        let neighbors = std::array::from_fn(|s| decomposition.neighbor(r, s / 2, s % 2 == 1));
        Self {
            comm,
            decomposition,
            neighbors,
        }
    }
}
