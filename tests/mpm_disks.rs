//! Sulsky's colliding elastic disks: they approach, touch, and rebound, and the total energy
//! (kinetic + strain) changes by a few percent at most.
//!
//! Bound: FLIP/USL MPM without contact dissipates a little energy at impact (the disks share
//! one velocity field, so the contact is perfectly "sticky" on the contact nodes while they
//! overlap, and the grid-to-particle transfer of FLIP is not exactly energy-conserving).
//! Published runs of this problem lose a few percent to about 10 % of the energy; we assert
//! |ΔE|/E₀ < 10 % at the end and never a gain above 1 % (an energy gain would mean an
//! unstable scheme).
//!
//! The energy bound is asserted for uGIMP, the shape function the reference uses for this
//! problem. Linear shape functions (with the light-node rule of `mpm::forces`) rebound too but
//! dissipate more through cell crossing (about 10 % at 20 cells/m); for them the test
//! asserts the rebound and that no energy is gained.

mod mpm_common;

use mpmice_engine::scene::ShapeFunction;
use mpmice_scenarios::scenes::mpm::colliding_disks;

#[test]
fn colliding_disks_rebound_with_bounded_energy_change() {
    for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
        let gimp = shape == ShapeFunction::Gimp;
        let mut s = colliding_disks();
        s.shape_function = shape;
        let (sim, m) = mpm_common::run(&s, 2);
        let de = mpm_common::num(&m, "energy_relative_change");
        let dev = mpm_common::num(&m, "energy_max_deviation");
        eprintln!(
            "colliding disks {shape:?} ({} steps): ΔE/E0 = {de:.4}, max |ΔE|/E0 = {dev:.4}, min gap = {:.4} m at t = {:.3} s, velocity ratio = {:.3}, rebounded = {}",
            sim.clock().step,
            mpm_common::num(&m, "min_gap"),
            mpm_common::num(&m, "time_of_min_gap"),
            mpm_common::num(&m, "velocity_ratio"),
            m["rebounded"]
        );
        assert_eq!(
            m["rebounded"],
            serde_json::Value::Bool(true),
            "{shape:?}: {m:?}"
        );
        if gimp {
            assert!(de.abs() < 0.10, "{shape:?}: energy change {de}");
        }
        assert!(de < 0.01, "{shape:?}: energy gain {de}");
    }
}
