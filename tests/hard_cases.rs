//! The hard-case battery (issue #9 E): every built-in scene whose description starts with
//! `hard-case:` watches the invariants of validation.md §3.0 on every step, and either stays
//! inside them to its end time or stops with a diagnosis that names the invariant — never
//! `ok` with a broken state.

use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{RunOptions, run};

/// The hard cases that stop today, and the invariant they stop at (see docs/stability.md).
/// None: a solid in tension and a solid leaving its cells asked step 5 for a non-positive
/// cell pressure, which the floor clamped, until step 5 solved its volume condition
/// unlinearised where the linear increment fails (`ice::pressure`).
const STOPS_AT: [(&str, &str); 0] = [];

#[test]
fn every_hard_case_watches_its_invariants_and_stays_inside_them_or_names_the_break() {
    let battery: Vec<_> = builtin::all()
        .into_iter()
        .filter(|b| b.description.starts_with("hard-case:"))
        .collect();
    assert!(battery.len() >= 8, "hard cases: {}", battery.len());
    for b in &battery {
        let scene = (b.make)();
        assert!(scene.watch_invariants, "{}: the watch is on", b.name);
        let s = run(
            &scene,
            &RunOptions {
                threads: 2,
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{}: {e}", b.name));
        let watch = &s.invariants["watch"];
        match STOPS_AT.iter().find(|(name, _)| *name == b.name) {
            None => {
                assert!(s.ok(), "{}: {}", b.name, s.status);
                assert_eq!(
                    watch["steps_checked"].as_u64(),
                    Some(s.steps + 1),
                    "{}: every step and the initial state were checked",
                    b.name
                );
                assert!(watch["max_closure_error"].as_f64().unwrap() <= 1e-12);
                assert!(watch["min_time_step_ratio"].as_f64().unwrap() >= 1e-3);
            }
            Some((_, invariant)) => {
                assert!(
                    s.status.starts_with(&format!(
                        "failed: invariant `{invariant}` broken after step"
                    )),
                    "{}: {}",
                    b.name,
                    s.status
                );
            }
        }
    }
}

#[test]
fn a_watched_run_stops_at_the_first_broken_invariant_and_keeps_the_state_before() {
    // The cylinder's heated gas drives step 5 below the pressure floor in a few cells of the
    // steel (in tension) once the load is high: unwatched it runs on (the clamps are counted),
    // watched it stops there with the diagnosis.
    let scene = (builtin::find("cylinder").unwrap().make)();
    let opts = |watch: bool| RunOptions {
        threads: 2,
        overrides: vec!["resolution=24".into(), format!("watch_invariants={watch}")],
        ..Default::default()
    };
    let unwatched = run(&scene, &opts(false)).unwrap();
    assert!(unwatched.ok(), "{}", unwatched.status);
    let clamped = unwatched.invariant("pressure_clamped_cells");
    let watched = run(&scene, &opts(true)).unwrap();
    if clamped > 0.0 {
        let first = unwatched.invariants["pressure_clamped_first_step"]
            .as_u64()
            .unwrap();
        let diagnosis = format!(
            "failed: invariant `pressure floor` broken after step {}: {} cell(s) clamped to the pressure floor in this step; the first, cell [",
            first + 1,
            watched.invariants["pressure_clamped_cells"]
        );
        // the stop names the cell and the non-positive pressure step 5 asked for there
        assert!(
            watched.status.starts_with(&diagnosis)
                && watched.status.contains("]: step 5 asked for P = -"),
            "{}",
            watched.status
        );
        assert_eq!(watched.steps, first + 1);
    } else {
        assert!(watched.ok(), "{}", watched.status);
    }
}
