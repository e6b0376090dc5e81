//! MPI carries the messages of a distributed run (`--features mpi`): `mpirun` starts this test
//! binary on 2 and 4 ranks (and it runs alone as a 1-rank world), each rank running one of the
//! `rank_*` programs below (ignored when the suite runs, started by name), which write what
//! they received to a file per rank. The tests compare those files with what the other ranks
//! sent: ring shifts both ways and an open chain through `sendrecv`, two messages in flight on
//! one tag, and `all_gather` and `gather` of lengths that differ per rank, including 0 bytes
//! and messages past the eager limit. A rank that panics must end the job (`MPI_Abort`)
//! instead of leaving the others waiting.

use mpmice_engine::dist::Comm;
use mpmice_engine::dist::mpi as dist_mpi;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The directory a rank program writes into, passed by the parent through `mpirun -x`.
const OUT_DIR: &str = "MPMICE_MPI_TEST_DIR";
/// Longest a job may take before it counts as hung (4 ranks share 2 cores).
const JOB_DEADLINE: Duration = Duration::from_secs(120);

/// Length of the message `rank` sends at exchange `tag`: 0, 1, a few hundred bytes, or over
/// 1 MiB (past Open MPI's eager limit, so the rendezvous protocol runs), by turns.
fn length(rank: usize, tag: u32) -> usize {
    match (3 * rank + tag as usize) % 4 {
        0 => 0,
        1 => 1,
        2 => 300 + rank,
        _ => (1 << 20) + 3 * rank,
    }
}

/// The message `rank` sends at exchange `tag`: bytes that tell sender and exchange apart.
fn message(rank: usize, tag: u32) -> Vec<u8> {
    (0..length(rank, tag))
        .map(|i| ((rank * 131 + tag as usize * 17 + i * 7) % 251) as u8)
        .collect()
}

/// A received buffer as its length and FNV-1a hash.
fn describe(buf: &[u8]) -> String {
    let hash = buf.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{} bytes {hash:016x}", buf.len())
}

fn describe_all(bufs: &[Vec<u8>]) -> String {
    bufs.iter()
        .map(|b| describe(b))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Neighbours of `rank` in a ring of `n`: (up, down).
fn ring(rank: usize, n: usize) -> (usize, usize) {
    ((rank + 1) % n, (rank + n - 1) % n)
}

/// Open chain: send up unless last, receive from below unless first (MPI_PROC_NULL ends).
fn chain(rank: usize, n: usize) -> (Option<usize>, Option<usize>) {
    ((rank + 1 < n).then_some(rank + 1), rank.checked_sub(1))
}

/// The report of rank `r` of `n`, from what it received (`got` in exchange order).
fn report(r: usize, n: usize, got: &Received) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "rank {r} of {n}");
    let _ = writeln!(s, "ring up: {}", describe(&got.ring_up));
    let _ = writeln!(s, "ring up again: {}", describe(&got.ring_up_again));
    let _ = writeln!(s, "ring down: {}", describe(&got.ring_down));
    let _ = writeln!(s, "chain up: {}", describe(&got.chain_up));
    let _ = writeln!(s, "all_gather: {}", describe_all(&got.all_gather));
    let _ = writeln!(
        s,
        "all_gather of nothing: {}",
        describe_all(&got.all_gather_empty)
    );
    let gathered = got.gather.as_deref().map_or("none".into(), describe_all);
    let _ = writeln!(s, "gather: {gathered}");
    let gathered = got
        .gather_empty
        .as_deref()
        .map_or("none".into(), describe_all);
    let _ = writeln!(s, "gather of nothing: {gathered}");
    s
}

struct Received {
    ring_up: Vec<u8>,
    ring_up_again: Vec<u8>,
    ring_down: Vec<u8>,
    chain_up: Vec<u8>,
    all_gather: Vec<Vec<u8>>,
    all_gather_empty: Vec<Vec<u8>>,
    gather: Option<Vec<Vec<u8>>>,
    gather_empty: Option<Vec<Vec<u8>>>,
}

/// What rank `r` of `n` must receive, from the messages the others send.
fn expected(r: usize, n: usize) -> Received {
    let (up, down) = ring(r, n);
    Received {
        ring_up: message(down, 1),
        ring_up_again: message(down, 7),
        ring_down: message(up, 2),
        chain_up: r.checked_sub(1).map_or_else(Vec::new, |s| message(s, 3)),
        all_gather: (0..n).map(|k| message(k, 4)).collect(),
        all_gather_empty: vec![Vec::new(); n],
        gather: (r == 0).then(|| (0..n).map(|k| message(k, 8)).collect()),
        gather_empty: (r == 0).then(|| vec![Vec::new(); n]),
    }
}

/// The exchanges, as the step loop makes them: point-to-point on the thread that initialised
/// MPI, the collectives from another thread (the schedule runs on a rayon pool thread).
fn exchange(comm: &dyn Comm) -> Received {
    let (r, n) = (comm.rank(), comm.size());
    let (up, down) = ring(r, n);
    // Two sends on tag 1 before either is received: MPI must deliver them in order.
    let ring_up = comm.sendrecv(Some(up), &message(r, 1), Some(down), 1);
    let ring_up_again = comm.sendrecv(Some(up), &message(r, 7), Some(down), 1);
    let ring_down = comm.sendrecv(Some(down), &message(r, 2), Some(up), 2);
    let (dest, src) = chain(r, n);
    let chain_up = comm.sendrecv(dest, &message(r, 3), src, 3);
    std::thread::scope(|s| {
        s.spawn(|| Received {
            ring_up,
            ring_up_again,
            ring_down,
            chain_up,
            all_gather: comm.all_gather(&message(r, 4)),
            all_gather_empty: comm.all_gather(&[]),
            gather: comm.gather(&message(r, 8)),
            gather_empty: comm.gather(&[]),
        })
        .join()
        .expect("collectives thread")
    })
}

fn out_dir() -> PathBuf {
    PathBuf::from(std::env::var_os(OUT_DIR).expect("started by mpirun from a test of this file"))
}

#[test]
#[ignore = "one rank of the job that `mpi_carries_..._on_1_2_and_4_ranks` starts with mpirun"]
fn rank_exchanges() {
    let (session, comm) = dist_mpi::init().expect("MPI starts at thread level Serialized");
    dist_mpi::abort_on_panic();
    assert!(
        matches!(
            dist_mpi::init(),
            Err(dist_mpi::MpiInitError::AlreadyInitialized)
        ),
        "a second init is refused"
    );
    let got = exchange(comm.as_ref());
    let (r, n) = (comm.rank(), comm.size());
    std::fs::write(out_dir().join(format!("rank{r}.txt")), report(r, n, &got)).expect("write");
    drop(comm);
    drop(session);
}

#[test]
#[ignore = "one rank of the job that `a_panicking_rank_ends_the_job` starts with mpirun"]
fn rank_panics_while_the_others_wait() {
    let (_session, comm) = dist_mpi::init().expect("MPI starts at thread level Serialized");
    dist_mpi::abort_on_panic();
    if comm.rank() == 1 {
        panic!("rank 1 fails on purpose");
    }
    // Waits for rank 1 forever unless its panic aborts the job.
    comm.all_gather(&[]);
    std::fs::write(out_dir().join("passed-the-barrier"), "").expect("write");
}

/// A finished job: its status and what it printed.
struct Job {
    status: ExitStatus,
    output: String,
}

/// Run the rank program `program` of this binary on `np` ranks with output in `dir`: under
/// `mpirun`, or for `np` = 1 started directly (an MPI singleton, as `mpmice run` without
/// `mpirun`).
fn mpirun(np: usize, program: &str, dir: &Path) -> Job {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("job directory");
    let this = std::env::current_exe().expect("test binary");
    let mut job = if np == 1 {
        Command::new(this)
    } else {
        let mut mpirun = Command::new("mpirun");
        let np = np.to_string();
        mpirun.args([
            "-np",
            &np,
            "--oversubscribe",
            "--bind-to",
            "none",
            "-x",
            OUT_DIR,
        ]);
        mpirun.arg(this);
        mpirun
    };
    job.args([program, "--exact", "--ignored", "--nocapture"])
        .arg("--test-threads=1")
        .env(OUT_DIR, dir)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        // Ranks waiting for a message yield the core (4 ranks on 2 cores).
        .env("OMPI_MCA_mpi_yield_when_idle", "1");
    wait_for(job, &format!("-np {np} {program}"), dir)
}

/// Run `job` with its output in `dir/job.log`, killing it if it outlives [`JOB_DEADLINE`].
fn wait_for(mut job: Command, name: &str, dir: &Path) -> Job {
    let log = dir.join("job.log");
    let file = std::fs::File::create(&log).expect("job log");
    let mut child = job
        .stdin(Stdio::null())
        .stdout(file.try_clone().expect("job log"))
        .stderr(file)
        .spawn()
        .expect("mpirun on PATH (Open MPI: apt-get install openmpi-bin libopenmpi-dev)");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for the job") {
            break status;
        }
        if start.elapsed() > JOB_DEADLINE {
            // SIGTERM lets mpirun take its ranks down with it.
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            std::thread::sleep(Duration::from_secs(5));
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{name} hung for {JOB_DEADLINE:?}:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let output = std::fs::read_to_string(&log).unwrap_or_default();
    Job { status, output }
}

fn job_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("mpi_comm-{name}"))
}

#[test]
fn mpi_carries_ring_shifts_and_collectives_of_every_length_on_1_2_and_4_ranks() {
    for np in [1, 2, 4] {
        let dir = job_dir(&format!("exchanges-np{np}"));
        let job = mpirun(np, "rank_exchanges", &dir);
        assert!(
            job.status.success(),
            "mpirun -np {np} failed:\n{}",
            job.output
        );
        for r in 0..np {
            let got =
                std::fs::read_to_string(dir.join(format!("rank{r}.txt"))).unwrap_or_else(|e| {
                    panic!("rank {r} of {np} wrote no report ({e}):\n{}", job.output)
                });
            assert_eq!(got, report(r, np, &expected(r, np)), "rank {r} of {np}");
        }
    }
}

#[test]
fn a_panicking_rank_ends_the_job() {
    let dir = job_dir("panic");
    let job = mpirun(2, "rank_panics_while_the_others_wait", &dir);
    assert!(!job.status.success(), "the job succeeded:\n{}", job.output);
    assert!(
        job.output.contains("rank 1 fails on purpose"),
        "the panic message is missing:\n{}",
        job.output
    );
    assert!(
        !dir.join("passed-the-barrier").exists(),
        "rank 0 passed a collective that rank 1 never entered"
    );
}

#[test]
fn the_collectives_see_empty_and_rendezvous_sized_messages() {
    // The lengths the jobs above exchange must keep covering both ends on 2 and 4 ranks.
    for n in [2, 4] {
        for tag in [4, 8] {
            let lengths: Vec<_> = (0..n).map(|k| length(k, tag)).collect();
            assert!(lengths.contains(&0), "{lengths:?}");
            assert!(lengths.iter().any(|&l| l > 1 << 20), "{lengths:?}");
        }
    }
}

/// `mpmice run` with `args` in `dir` on `np` ranks under mpirun (`np` = 1: started directly).
fn mpmice_on(np: usize, args: &[&str], dir: &Path) -> Job {
    let bin = env!("CARGO_BIN_EXE_mpmice");
    let mut job = if np == 1 {
        Command::new(bin)
    } else {
        let mut m = Command::new("mpirun");
        m.args([
            "-np",
            &np.to_string(),
            "--oversubscribe",
            "--bind-to",
            "none",
            bin,
        ]);
        m
    };
    job.args(args)
        .current_dir(dir)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_mpi_yield_when_idle", "1");
    wait_for(job, &format!("-np {np} mpmice {args:?}"), dir)
}

/// `mpirun -np 2` and `-np 4` of `mpmice run` write the checkpoint of the 1-rank run byte for
/// byte: a shock tube cut in 2, and the two-gas 2D bench on a 2×2 rank grid.
#[test]
fn mpmice_run_under_mpirun_gives_the_one_rank_checkpoint() {
    let dir = job_dir("mpmice-run");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("job directory");
    let cases: [(&str, &[&str], usize); 2] = [
        ("sod", &["--set", "resolution=120"], 2),
        (
            "bench-gas",
            &["--set", "resolution=32", "--max-steps", "15"],
            4,
        ),
    ];
    for (scene, sets, np) in cases {
        let mut ckpts = Vec::new();
        for n in [1, np] {
            let out = format!("{scene}-np{n}");
            let ck = format!("{out}.ck");
            let mut args = vec!["run", scene, "--quiet", "--threads", "1", "--out", &out];
            args.extend_from_slice(sets);
            args.extend_from_slice(&["--checkpoint", &ck]);
            let job = mpmice_on(n, &args, &dir);
            assert!(
                job.status.success(),
                "{scene} on {n} ranks:\n{}",
                job.output
            );
            ckpts.push(std::fs::read(dir.join(&ck)).expect("checkpoint"));
        }
        assert!(
            ckpts[0] == ckpts[1],
            "{scene}: the checkpoint of {np} ranks differs from 1 rank's"
        );
    }
}
