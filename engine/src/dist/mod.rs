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
    /// What this rank's exchanges have sent.
    pub traffic: Arc<Traffic>,
}

/// Bytes and messages a rank's ghost-layer exchanges have sent (the collectives not counted).
#[derive(Debug, Default)]
pub struct Traffic {
    /// Bytes sent.
    pub bytes: std::sync::atomic::AtomicU64,
    /// Messages sent.
    pub messages: std::sync::atomic::AtomicU64,
}

impl Traffic {
    /// Count one message of `bytes` bytes.
    pub fn sent(&self, bytes: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        self.bytes.fetch_add(bytes as u64, Relaxed);
        self.messages.fetch_add(1, Relaxed);
    }

    /// (bytes, messages) so far.
    pub fn totals(&self) -> (u64, u64) {
        use std::sync::atomic::Ordering::Relaxed;
        (self.bytes.load(Relaxed), self.messages.load(Relaxed))
    }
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
            traffic: Arc::default(),
        }
    }
}
