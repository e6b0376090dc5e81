//! A soft neo-Hookean block dropped onto a fixed floor (large deformation at impact): the run
//! stays healthy (finite, J > 0 everywhere, checked by the step-13 health check and here) and
//! particle mass is conserved exactly.

mod mpm_common;

use mpmice_engine::scene::ShapeFunction;
use mpmice_scenarios::scenes::mpm::elastic_drop;

#[test]
fn elastic_drop_stays_finite_and_conserves_mass() {
    for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
        let mut s = elastic_drop();
        s.shape_function = shape;
        let (sim, m) = mpm_common::run(&s, 2);
        let (min_j, vmax, dm) = (
            mpm_common::num(&m, "min_J"),
            mpm_common::num(&m, "max_speed"),
            mpm_common::num(&m, "mass_change"),
        );
        eprintln!(
            "elastic drop {shape:?} ({} steps): min J = {min_j:.3}, max |v| = {vmax:.3} m/s, mass change = {dm:e}",
            sim.clock().step
        );
        assert!(min_j > 0.0 && min_j.is_finite(), "{shape:?}: min J {min_j}");
        // Large deformation really happened: the block compresses by more than 10 % somewhere.
        assert!(
            min_j < 0.9,
            "{shape:?}: min J {min_j}: no large deformation"
        );
        // Free fall from 0.4 m gives 2.8 m/s; nothing may move much faster than that.
        assert!(
            vmax.is_finite() && vmax < 2.0 * (2.0f64 * 9.8 * 0.4).sqrt(),
            "{shape:?}: max speed {vmax}"
        );
        assert_eq!(dm, 0.0, "{shape:?}");
    }
}
