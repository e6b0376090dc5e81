//! Driving a distributed run: every rank builds the simulation of its block
//! ([`mpmice_systems::setup::build_rank`]) and steps it; the exchange systems and the per-step
//! reductions keep the ranks in lock-step. At the end (and at every output), the owned cells
//! of every rank are gathered to rank 0 and pasted into the whole-grid world, so that
//! output, invariants and checkpoints are those of one rank — bit for bit the 1-rank state.
//!
//! [`run_threads`] runs the ranks as threads of this process ([`ThreadComm`]): the tests'
//! way to prove a decomposition without MPI, and `mpmice run --ranks N` without MPI.

use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::dist::{Block, Comm, Decomposition, Rank, ThreadComm, balanced_ranks};
use mpmice_engine::error::{RunFailure, SceneError, SceneErrors};
use mpmice_engine::grid::Grid;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::{FaceBc, Scene};
use mpmice_engine::sim::Simulation;
use mpmice_systems::models::ModelRegistry;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;

/// The decomposition of `scene` over `ranks` (`None`: a balanced grid of `n` ranks that does
/// not cut a hydrostatic column's gravity axis).
pub fn decompose(
    scene: &Scene,
    n: usize,
    ranks: Option<[usize; 3]>,
) -> Result<Decomposition, SceneErrors> {
    let grid = scene.whole_grid();
    let bcs = scene.domain.boundaries.as_array();
    let periodic = [0, 1, 2].map(|d| d < grid.dim && bcs[2 * d] == FaceBc::Periodic);
    let keep = [0, 1, 2].map(|d| scene.gravity[d] != 0.0);
    let ranks = ranks.unwrap_or_else(|| balanced_ranks(n, grid.cells, grid.dim, keep));
    if ranks.iter().product::<usize>() != n {
        return Err(one_error(
            "ranks",
            format!("a rank grid of {ranks:?} has not {n} ranks"),
        ));
    }
    for d in grid.dim..3 {
        if ranks[d] != 1 {
            return Err(one_error(
                "ranks",
                format!(
                    "the scene has {} axes: ranks along {} must be 1",
                    grid.dim,
                    ["x", "y", "z"][d]
                ),
            ));
        }
    }
    let dec =
        Decomposition::uniform(grid.cells, ranks, periodic).map_err(|e| one_error("ranks", e))?;
    mpmice_systems::setup::distributable(scene, &dec)?;
    Ok(dec)
}

fn one_error(field: &str, msg: String) -> SceneErrors {
    SceneErrors(vec![SceneError::new(field, msg)])
}

/// Local storage ranges of the cells a rank owns: its interior cells, and the ghost cells on
/// the domain's faces (a periodic axis's too, whose ghosts the wrap fills with the 1-rank
/// values); the ghosts of faces inside the domain belong to the neighbour.
pub fn owned_storage(block: &Block, grid: &Grid) -> [Range<usize>; 3] {
    std::array::from_fn(|d| {
        if !grid.active(d) {
            return 0..1;
        }
        let lo = usize::from(block.lo[d] > 0);
        let hi = grid.cells[d] + 2 - usize::from(block.hi[d] < block.global[d]);
        lo..hi
    })
}

/// The owned cells of one rank: its block and the owned storage box of every cell field.
#[derive(Serialize, Deserialize)]
pub struct OwnedCells {
    block: Block,
    /// Local storage box (per axis) the columns below hold, x fastest.
    boxed: [Range<usize>; 3],
    clock: SimClock,
    materials: Vec<(usize, CellFields)>,
    shared: Option<SharedCells>,
}

fn cut<T: Copy>(src: &[T], dims: [usize; 3], b: &[Range<usize>; 3]) -> Vec<T> {
    let mut out = Vec::with_capacity(b.iter().map(|r| r.len()).product());
    for k in b[2].clone() {
        for j in b[1].clone() {
            let row = dims[0] * (j + dims[1] * k);
            out.extend_from_slice(&src[row + b[0].start..row + b[0].end]);
        }
    }
    out
}

fn paste<T: Copy>(
    dst: &mut [T],
    dims: [usize; 3],
    b: &[Range<usize>; 3],
    off: [usize; 3],
    src: &[T],
) {
    let mut at = 0;
    let w = b[0].len();
    for k in b[2].clone() {
        for j in b[1].clone() {
            let row = dims[0] * ((j + off[1]) + dims[1] * (k + off[2])) + off[0];
            dst[row + b[0].start..row + b[0].end].copy_from_slice(&src[at..at + w]);
            at += w;
        }
    }
}

fn cut_cells(cf: &CellFields, dims: [usize; 3], b: &[Range<usize>; 3]) -> CellFields {
    CellFields {
        mass: cut(&cf.mass, dims, b),
        vel: cut(&cf.vel, dims, b),
        temp: cut(&cf.temp, dims, b),
        sp_vol: cut(&cf.sp_vol, dims, b),
        vol_frac: cut(&cf.vol_frac, dims, b),
        rho_micro: cut(&cf.rho_micro, dims, b),
        sound_speed: cut(&cf.sound_speed, dims, b),
        kappa: cut(&cf.kappa, dims, b),
    }
}

impl OwnedCells {
    /// The owned cells of the rank simulated in `world`.
    pub fn of(world: &mut World) -> Self {
        let grid = world.resource::<GridRes>().0.clone();
        let rank = world.resource::<Rank>().clone();
        let block = rank.decomposition.block(rank.comm.rank());
        let boxed = owned_storage(&block, &grid);
        let dims = grid.cell_dims();
        let mut q = world.query::<(&Material, &CellFields)>();
        let mut materials: Vec<(usize, CellFields)> = q
            .iter(world)
            .map(|(m, cf)| (m.index, cut_cells(cf, dims, &boxed)))
            .collect();
        materials.sort_by_key(|(i, _)| *i);
        let shared = world.get_resource::<SharedCells>().map(|s| SharedCells {
            press_eq: cut(&s.press_eq, dims, &boxed),
            press: cut(&s.press, dims, &boxed),
            del_press: cut(&s.del_press, dims, &boxed),
            press_eq_iters: cut(&s.press_eq_iters, dims, &boxed),
        });
        Self {
            block,
            boxed,
            clock: world.resource::<SimClock>().clone(),
            materials,
            shared,
        }
    }

    /// Paste these cells into the whole-grid `world` (its storage index = the local one plus
    /// the block's offset).
    pub fn paste_into(&self, world: &mut World) {
        let grid = world.resource::<GridRes>().0.clone();
        let dims = grid.cell_dims();
        let off = self.block.lo;
        let b = &self.boxed;
        let mut q = world.query::<(&Material, &mut CellFields)>();
        for (m, mut cf) in q.iter_mut(world) {
            let Some((_, src)) = self.materials.iter().find(|(i, _)| *i == m.index) else {
                continue;
            };
            paste(&mut cf.mass, dims, b, off, &src.mass);
            paste(&mut cf.vel, dims, b, off, &src.vel);
            paste(&mut cf.temp, dims, b, off, &src.temp);
            paste(&mut cf.sp_vol, dims, b, off, &src.sp_vol);
            paste(&mut cf.vol_frac, dims, b, off, &src.vol_frac);
            paste(&mut cf.rho_micro, dims, b, off, &src.rho_micro);
            paste(&mut cf.sound_speed, dims, b, off, &src.sound_speed);
            paste(&mut cf.kappa, dims, b, off, &src.kappa);
        }
        if let (Some(src), Some(mut s)) = (&self.shared, world.get_resource_mut::<SharedCells>()) {
            paste(&mut s.press_eq, dims, b, off, &src.press_eq);
            paste(&mut s.press, dims, b, off, &src.press);
            paste(&mut s.del_press, dims, b, off, &src.del_press);
            paste(&mut s.press_eq_iters, dims, b, off, &src.press_eq_iters);
        }
        *world.resource_mut::<SimClock>() = self.clock.clone();
    }
}

/// Gather every rank's owned cells to rank 0 and paste them into `whole` (rank 0's
/// whole-grid world; `None` on the other ranks).
pub fn gather_into(rank_world: &mut World, whole: Option<&mut World>) {
    let comm = rank_world.resource::<Rank>().comm.clone();
    let mine = rmp_serde::to_vec(&OwnedCells::of(rank_world)).expect("owned cells encode");
    if let (Some(all), Some(whole)) = (comm.gather(&mine), whole) {
        for bytes in all {
            let piece: OwnedCells = rmp_serde::from_slice(&bytes).expect("owned cells decode");
            piece.paste_into(whole);
        }
    }
}

/// Why a distributed run stopped early.
pub type Stop = RunFailure;

/// What a rank thread ends with: its failure, if any, and its encoded owned cells.
type RankEnd = Result<(Option<Stop>, Vec<u8>), SceneErrors>;

/// Run `scene` on the ranks of `dec` as threads of this process (`threads` rayon workers
/// each), for at most `max_steps` steps or to the end time. Returns the whole-grid
/// simulation holding the gathered final state, and the failure that stopped the ranks (the
/// same on every rank), if any.
pub fn run_threads(
    scene: &Scene,
    models: &ModelRegistry,
    dec: &Decomposition,
    threads: usize,
    max_steps: Option<u64>,
) -> Result<(Simulation, Option<Stop>), SceneErrors> {
    let whole = mpmice_systems::setup::build_with(scene, models, threads)?;
    let comms = ThreadComm::world(dec.size());
    let results: Vec<RankEnd> = std::thread::scope(|s| {
        let handles: Vec<_> = comms
            .into_iter()
            .map(|comm| {
                s.spawn(move || {
                    let comm: Arc<dyn Comm> = Arc::new(comm);
                    let rank = Rank::new(comm.clone(), dec.clone());
                    let mut sim = mpmice_systems::setup::build_rank(scene, models, rank, threads)?;
                    let stop = step_to_end(&mut sim, max_steps);
                    let mine = rmp_serde::to_vec(&OwnedCells::of(&mut sim.world))
                        .expect("owned cells encode");
                    Ok((stop, mine))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("rank thread"))
            .collect()
    });
    let mut whole = whole;
    let mut stop = None;
    for r in results {
        let (s, bytes) = r?;
        stop = stop.or(s);
        let piece: OwnedCells = rmp_serde::from_slice(&bytes).expect("owned cells decode");
        piece.paste_into(&mut whole.world);
    }
    Ok((whole, stop))
}

/// Step until the end time or `max_steps`, or a failure (every rank sees the same one).
pub fn step_to_end(sim: &mut Simulation, max_steps: Option<u64>) -> Option<Stop> {
    let limit = max_steps.unwrap_or(u64::MAX);
    sim.run_while(
        |w| {
            let c = w.resource::<SimClock>();
            c.step < limit && c.time < c.end_time * (1.0 - 1e-12)
        },
        |_| {},
    )
    .err()
}
