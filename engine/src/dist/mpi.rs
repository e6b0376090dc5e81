//! The [`Comm`] of a distributed run launched by `mpirun`: every rank is one process and
//! [`MpiComm`] carries the ghost-layer messages, reductions and output gathers of
//! [`super::comm`] over MPI's world communicator (built only with the `mpi` feature).
//!
//! * [`Comm::sendrecv`] is a nonblocking send to `dest` and a matched probe and receive from
//!   `src`, completed before it returns: `MPI_Sendrecv` for a message whose length the
//!   receiver does not know, so a shift around a periodic ring of ranks cannot deadlock. MPI
//!   delivers messages of one source, tag and communicator in the order sent.
//! * [`Comm::all_gather`] and [`Comm::gather`] first gather every rank's length, then the bytes
//!   with `MPI_Allgatherv` / `MPI_Gatherv` into one buffer, split per rank in rank order.
//!
//! # Threads
//!
//! [`init`] asks for `MPI_THREAD_SERIALIZED` and fails unless it is granted: the step loop runs
//! inside the rayon pool's `install`, so the exchange systems call MPI from a pool thread,
//! not from the thread that initialised MPI (which `MPI_THREAD_FUNNELED` would require), but
//! never from two threads at once and never inside a parallel loop. [`MpiComm`] also takes a
//! lock around every call, so that two threads sharing it still call MPI one at a time.
//!
//! # Use
//!
//! `main` calls [`init`], then [`abort_on_panic`], keeps the [`MpiSession`] until the run is
//! over and drops it before `std::process::exit` (which runs no destructors; a rank that exits
//! without `MPI_Finalize` makes `mpirun` end the job as failed).
//!
//! # Failures
//!
//! A rank that meets an error must not leave the others waiting for its next message. The
//! run driver all-gathers every rank's status after each step, so all ranks stop together at
//! the first failure and report it. What cannot reach that point (a panic, a length MPI
//! cannot count) ends the whole job with [`abort`] (`MPI_Abort`). Without [`abort_on_panic`]'s
//! hook a panic would unwind through the session guard into `MPI_Finalize`, which waits for
//! the ranks still blocked in the exchange the panicking rank never joins: the job would hang.
//! MPI's own errors (a tag above `MPI_TAG_UB`, at least 32767 by the standard and 2³¹ − 1 in
//! Open MPI; a dead peer) are fatal to the job under MPI's default error handler.

use super::comm::{Comm, Tag};
use mpi::Count;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives, Destination, Root, Source};
use mpi::{Threading, request};
use std::sync::{Arc, Mutex};

/// Why MPI could not be started for a run.
#[derive(Debug, thiserror::Error)]
pub enum MpiInitError {
    /// `MPI_Init_thread` had already been called in this process.
    #[error("MPI is already initialised in this process")]
    AlreadyInitialized,
    /// The library grants less than `MPI_THREAD_SERIALIZED` (MPI is finalised again).
    #[error("the MPI library grants thread level {0:?}; mpmice needs Serialized")]
    ThreadLevel(Threading),
}

/// MPI, initialised for the life of a run: dropping it calls `MPI_Finalize`. Keep it in
/// `main`, on the thread that called [`init`], until after the last call through the
/// communicator (MPI must be finalised on the thread that initialised it).
pub struct MpiSession {
    _universe: Universe,
}

/// Initialise MPI at thread level `Serialized` and return the session guard with the world
/// communicator. Outside `mpirun` this is a 1-rank world (an MPI singleton).
pub fn init() -> Result<(MpiSession, Arc<dyn Comm>), MpiInitError> {
    let (universe, granted) = mpi::initialize_with_threading(Threading::Serialized)
        .ok_or(MpiInitError::AlreadyInitialized)?;
    if granted < Threading::Serialized {
        drop(universe);
        return Err(MpiInitError::ThreadLevel(granted));
    }
    let world = universe.world();
    let comm = MpiComm {
        rank: index(world.rank()),
        size: index(world.size()),
        calls: Mutex::new(()),
    };
    Ok((
        MpiSession {
            _universe: universe,
        },
        Arc::new(comm),
    ))
}

/// End every rank of the job with exit status `code` (`MPI_Abort` on the world), or this
/// process alone when MPI is not running.
pub fn abort(code: i32) -> ! {
    if mpi::environment::is_initialized() && !mpi::environment::is_finalized() {
        SimpleCommunicator::world().abort(code)
    }
    std::process::exit(code)
}

/// Make a panic on any thread of this rank print its message and then [`abort`] the job with
/// status 101 (a panicking Rust process's status), instead of leaving the other ranks blocked.
/// The hook may call `MPI_Abort` while another thread of this rank is inside MPI, which
/// `Serialized` does not strictly allow; the job ends either way.
pub fn abort_on_panic() {
    let print = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        print(info);
        abort(101);
    }));
}

/// A rank of MPI's world communicator.
pub struct MpiComm {
    rank: usize,
    size: usize,
    /// Held for every MPI call: `Serialized` allows one calling thread at a time.
    calls: Mutex<()>,
}

impl MpiComm {
    fn serialized(&self) -> std::sync::MutexGuard<'_, ()> {
        self.calls.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A rank or count from MPI (never negative) as an index.
fn index(n: Count) -> usize {
    usize::try_from(n).unwrap_or_else(|_| fail(&format!("MPI returned a negative rank {n}")))
}

/// An index as an MPI rank or count, which are 32-bit.
fn count(n: usize, what: &str) -> Count {
    Count::try_from(n).unwrap_or_else(|_| fail(&format!("{what} {n} exceeds MPI's 32-bit count")))
}

/// Report an error no caller can handle and end the job.
fn fail(message: &str) -> ! {
    eprintln!("mpmice: MPI: {message}");
    abort(1)
}

/// Per-rank lengths as MPI counts and their offsets into one buffer.
fn partition(lengths: &[Count]) -> (Vec<Count>, usize) {
    let mut displs = Vec::with_capacity(lengths.len());
    let mut total = 0usize;
    for &n in lengths {
        displs.push(count(total, "gathered message length"));
        total += index(n);
    }
    count(total, "gathered message length");
    (displs, total)
}

/// `data`, or for no bytes an empty slice of a real array: an empty slice's dangling address
/// (1 for bytes) is Open MPI's `MPI_IN_PLACE`, which a collective would take for "in place".
fn real_address(data: &[u8]) -> &[u8] {
    static NOTHING: [u8; 1] = [0];
    if data.is_empty() { &NOTHING[..0] } else { data }
}

/// A receive buffer of `total` bytes whose address is real even when `total` is 0.
fn receive_buffer(total: usize) -> Vec<u8> {
    let mut flat = vec![0u8; total.max(1)];
    flat.truncate(total);
    flat
}

/// The rank-order pieces of a gathered buffer.
fn split(flat: &[u8], lengths: &[Count], displs: &[Count]) -> Vec<Vec<u8>> {
    lengths
        .iter()
        .zip(displs)
        .map(|(&n, &d)| flat[index(d)..index(d) + index(n)].to_vec())
        .collect()
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn sendrecv(&self, dest: Option<usize>, data: &[u8], src: Option<usize>, tag: Tag) -> Vec<u8> {
        let _one_caller = self.serialized();
        let world = SimpleCommunicator::world();
        let tag = Count::try_from(tag)
            .unwrap_or_else(|_| fail(&format!("message tag {tag} exceeds MPI's tags")));
        count(data.len(), "message length");
        request::scope(|scope| {
            let sent = dest.map(|d| {
                world
                    .process_at_rank(count(d, "rank"))
                    .immediate_send_with_tag(scope, real_address(data), tag)
            });
            let received = src.map_or_else(Vec::new, |s| {
                let probed = world
                    .process_at_rank(count(s, "rank"))
                    .matched_probe_with_tag(tag);
                probed.matched_receive_vec::<u8>().0
            });
            if let Some(request) = sent {
                request.wait();
            }
            received
        })
    }

    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        let _one_caller = self.serialized();
        let world = SimpleCommunicator::world();
        let mine = count(data.len(), "message length");
        let mut lengths = vec![0 as Count; self.size];
        world.all_gather_into(&mine, &mut lengths[..]);
        let (displs, total) = partition(&lengths);
        let mut flat = receive_buffer(total);
        let mut into = PartitionMut::new(&mut flat[..], &lengths[..], &displs[..]);
        world.all_gather_varcount_into(real_address(data), &mut into);
        split(&flat, &lengths, &displs)
    }

    fn gather(&self, data: &[u8]) -> Option<Vec<Vec<u8>>> {
        let _one_caller = self.serialized();
        let world = SimpleCommunicator::world();
        let root = world.process_at_rank(0);
        let mine = count(data.len(), "message length");
        if self.rank != 0 {
            root.gather_into(&mine);
            root.gather_varcount_into(real_address(data));
            return None;
        }
        let mut lengths = vec![0 as Count; self.size];
        root.gather_into_root(&mine, &mut lengths[..]);
        let (displs, total) = partition(&lengths);
        let mut flat = receive_buffer(total);
        let mut into = PartitionMut::new(&mut flat[..], &lengths[..], &displs[..]);
        root.gather_varcount_into_root(real_address(data), &mut into);
        Some(split(&flat, &lengths, &displs))
    }
}
