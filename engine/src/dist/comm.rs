//! Message passing between the ranks of a distributed run: the [`Comm`] trait the exchange
//! systems call, with [`ThreadComm`] (ranks as threads of one process, for tests and for
//! `mpmice run --ranks` without MPI). An MPI implementation lives behind the `mpi` feature.
//!
//! Every operation is collective over the ranks it names and blocking: a halo exchange is a
//! [`Comm::sendrecv`] (send to one peer, receive from another, as `MPI_Sendrecv`, so a shift
//! around a periodic ring of ranks cannot deadlock), reductions are an [`Comm::all_gather`]
//! folded in rank order on every rank (so every rank gets the same bits), and output gathers to
//! rank 0.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Condvar, Mutex};

/// Message tags: one per exchange point, so that two exchanges in flight never mix.
pub type Tag = u32;

/// A communicator of `size` ranks.
pub trait Comm: Send + Sync {
    /// This rank, `0..size`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Send `data` to `dest` (if any) and receive from `src` (if any) with `tag`; returns
    /// what `src` sent (empty without `src`).
    fn sendrecv(&self, dest: Option<usize>, data: &[u8], src: Option<usize>, tag: Tag) -> Vec<u8>;
    /// Every rank's `data`, in rank order, on every rank.
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>>;
    /// Every rank's `data`, in rank order, on rank 0 (`None` on the others).
    fn gather(&self, data: &[u8]) -> Option<Vec<Vec<u8>>>;
}

/// One rank's view of the single-rank communicator (a 1-rank run never calls it: no
/// exchange system is scheduled; it exists so that code paths can be written once).
#[derive(Clone, Copy, Debug, Default)]
pub struct SelfComm;

impl Comm for SelfComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn sendrecv(&self, dest: Option<usize>, data: &[u8], src: Option<usize>, _tag: Tag) -> Vec<u8> {
        assert!(
            dest.unwrap_or(0) == 0 && src.unwrap_or(0) == 0,
            "SelfComm has one rank"
        );
        if src.is_some() {
            data.to_vec()
        } else {
            Vec::new()
        }
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        vec![data.to_vec()]
    }
    fn gather(&self, data: &[u8]) -> Option<Vec<Vec<u8>>> {
        Some(vec![data.to_vec()])
    }
}

/// Queued messages per (source, destination, tag).
type Mailboxes = HashMap<(usize, usize, Tag), VecDeque<Vec<u8>>>;

/// Mailboxes shared by the ranks of one process: messages queued per (source, destination,
/// tag), delivered in the order sent.
#[derive(Default)]
struct Post {
    boxes: Mutex<Mailboxes>,
    arrived: Condvar,
}

impl Post {
    fn put(&self, from: usize, to: usize, tag: Tag, data: Vec<u8>) {
        let mut b = self.boxes.lock().expect("mailbox lock");
        b.entry((from, to, tag)).or_default().push_back(data);
        self.arrived.notify_all();
    }

    fn take(&self, from: usize, to: usize, tag: Tag) -> Vec<u8> {
        let mut b = self.boxes.lock().expect("mailbox lock");
        loop {
            if let Some(m) = b.get_mut(&(from, to, tag)).and_then(|q| q.pop_front()) {
                return m;
            }
            b = self.arrived.wait(b).expect("mailbox lock");
        }
    }
}

/// Tags of the collectives (exchange points use small tags).
const TAG_ALL_GATHER: Tag = u32::MAX;
const TAG_GATHER: Tag = u32::MAX - 1;

/// Ranks as threads of one process: each rank holds one `ThreadComm` (from
/// [`ThreadComm::world`]) and runs on its own thread. Sends are buffered, so they never block.
#[derive(Clone)]
pub struct ThreadComm {
    rank: usize,
    size: usize,
    post: Arc<Post>,
}

impl ThreadComm {
    /// The communicators of `size` ranks sharing one post.
    pub fn world(size: usize) -> Vec<ThreadComm> {
        assert!(size >= 1, "a communicator needs at least one rank");
        let post = Arc::new(Post::default());
        (0..size)
            .map(|rank| ThreadComm {
                rank,
                size,
                post: post.clone(),
            })
            .collect()
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn sendrecv(&self, dest: Option<usize>, data: &[u8], src: Option<usize>, tag: Tag) -> Vec<u8> {
        if let Some(d) = dest {
            self.post.put(self.rank, d, tag, data.to_vec());
        }
        match src {
            Some(s) => self.post.take(s, self.rank, tag),
            None => Vec::new(),
        }
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        for d in 0..self.size {
            self.post.put(self.rank, d, TAG_ALL_GATHER, data.to_vec());
        }
        (0..self.size)
            .map(|s| self.post.take(s, self.rank, TAG_ALL_GATHER))
            .collect()
    }
    fn gather(&self, data: &[u8]) -> Option<Vec<Vec<u8>>> {
        self.post.put(self.rank, 0, TAG_GATHER, data.to_vec());
        (self.rank == 0).then(|| {
            (0..self.size)
                .map(|s| self.post.take(s, 0, TAG_GATHER))
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ring_shift_and_the_collectives_deliver_in_rank_order() {
        let comms = ThreadComm::world(3);
        let got: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = comms
                .iter()
                .map(|c| {
                    s.spawn(move || {
                        let (r, n) = (c.rank(), c.size());
                        let up = (r + 1) % n;
                        let down = (r + n - 1) % n;
                        let shifted = c.sendrecv(Some(up), &[r as u8], Some(down), 7);
                        let all = c.all_gather(&[10 + r as u8]);
                        let root = c.gather(&[20 + r as u8]);
                        (shifted, all, root)
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (r, (shifted, all, root)) in got.iter().enumerate() {
            assert_eq!(shifted, &vec![((r + 2) % 3) as u8]);
            assert_eq!(all, &vec![vec![10], vec![11], vec![12]]);
            assert_eq!(root.is_some(), r == 0);
        }
        assert_eq!(got[0].2, Some(vec![vec![20], vec![21], vec![22]]));
    }
}
