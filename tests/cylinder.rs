//! The MPM twin of the paper's pressurised cylinder (`cylinder-mpm`) against Lamé, and the
//! surface-pressure load it uses: the stress error at 24 and 48 cells (bounds from the
//! convergence study in docs/studies/cylinder-mpm), the quasi-static state, the bore and outer
//! displacements, the total load on the bore, and that the load is scheduled only when a scene
//! declares it.

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{Fill, LoadSpec};
use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{self, RunOptions};
use mpmice_systems::models::ModelRegistry;
use mpmice_systems::mpm::surface_pressure::SurfacePressureLoads;

fn cylinder() -> mpmice_engine::scene::Scene {
    (builtin::find("cylinder-mpm").expect("registered").make)()
}

fn run_at(resolution: usize) -> runner::Summary {
    run_with(&[format!("resolution={resolution}")])
}

fn run_with(overrides: &[String]) -> runner::Summary {
    let what = overrides.join(" ");
    let opts = RunOptions {
        threads: 2,
        overrides: overrides.to_vec(),
        ..Default::default()
    };
    let s = runner::run(&cylinder(), &opts).expect("runs");
    assert!(s.ok(), "{what}: {}", s.status);
    s
}

#[test]
fn twin_converges_to_lame_at_24_and_48_cells() {
    let coarse = run_at(24);
    let fine = run_at(48);
    for s in [&coarse, &fine] {
        // Quasi-static (§1.4): kinetic energy below 1e-6 of the strain energy and E_Σ steady
        // over the last 0.5 ms.
        assert_eq!(
            s.metrics["quasi_static"],
            serde_json::Value::Bool(true),
            "{s:?}"
        );
        assert!(s.metric("kinetic_to_strain_energy") < 1e-6);
        assert!(s.metric("stress_error_window_change") < 0.01);
        assert_eq!(s.metric("inner_pressure"), 19.4e6, "the ramp has reached P");
        // Bore and outer displacements within 1 % of Lamé (measured: bore −0.82 % at 24
        // cells, −0.37 % at 48; the bore load of the particles within h_p of the bore,
        // built for the centre rule's lattice, gave the clipped layout −1.46 % at 24).
        assert!(s.metric("u_inner_error").abs() < 0.01, "{:?}", s.metrics);
        assert!(s.metric("u_outer_error").abs() < 0.01, "{:?}", s.metrics);
    }
    // Measured E_Σ (clipped, the default): 0.0400 (24), 0.0231 (48), 0.0116 (96), order 0.89
    // (docs/studies/cylinder-mpm); the centre rule's lattice 0.0480, 0.0254.
    let (e24, e48) = (coarse.metric("stress_error"), fine.metric("stress_error"));
    assert!(e24 < 0.05, "E_Σ(24) = {e24}");
    // First order or close to it: E(48)/E(24) < 2^(−0.7) (measured 0.579, order 0.79).
    assert!(
        e48 < e24 * 2f64.powf(-0.7),
        "E_Σ(24) = {e24}, E_Σ(48) = {e48}"
    );
    assert!(fine.metric("stress_error_rtheta") < coarse.metric("stress_error_rtheta"));
    assert!(fine.metric("pressure_error") < coarse.metric("pressure_error"));
}

/// Linear shape functions on the twin (its particles never cross a cell): with the bore load
/// accelerating light nodes by the same rule as the internal force (as if they had the
/// light-node mass), E_Σ at 48 cells is no worse than uGIMP's; while the load skipped the
/// nodes below 10 % of a full node's mass it was 3 % worse (0.02654 against 0.02569, centre
/// rule). Measured with the clipped layout: 0.02032 against 0.02312.
#[test]
fn linear_twin_is_as_accurate_as_gimp_at_48_cells() {
    let error = |shape: &str| {
        let s = run_with(&["resolution=48".into(), format!("shape_function={shape}")]);
        assert_eq!(s.metrics["quasi_static"], serde_json::Value::Bool(true));
        s.metric("stress_error")
    };
    let (linear, gimp) = (error("linear"), error("gimp"));
    eprintln!("cylinder-mpm at 48 cells: E_Σ linear {linear:.5}, uGIMP {gimp:.5}");
    assert!(linear <= gimp, "linear {linear} against uGIMP {gimp}");
}

#[test]
fn the_bore_load_covers_the_quarter_arc_exactly() {
    for fill in [Fill::Centre, Fill::Clipped] {
        let mut scene = cylinder()
            .with_overrides(&["resolution=24".into()])
            .unwrap();
        scene.materials[0].fill = fill;
        let mut sim = mpmice_systems::setup::build(&scene, 1).unwrap();
        let loads: Vec<SurfacePressureLoads> = sim
            .world
            .query::<&SurfacePressureLoads>()
            .iter(&sim.world)
            .cloned()
            .collect();
        assert_eq!(loads.len(), 1);
        let load = &loads[0].loads[0];
        // The quarter bore: arc π/2 · 0.5 m on a 1 m thick slab.
        let area: f64 = load.area.iter().sum();
        assert!(
            (area - std::f64::consts::FRAC_PI_2 * 0.5).abs() < 1e-12,
            "{fill:?}: Σ A_p = {area}"
        );
        assert!(load.area.iter().all(|a| *a > 0.0));
        let p = {
            let mut qp = sim.world.query::<&mpmice_engine::components::Particles>();
            qp.iter(&sim.world).next().unwrap().clone()
        };
        // Surface particles: those of the sub-cells (h = Δx/2 = 0.025 m at 24 cells over
        // 1.2 m) the bore cuts, or the nearest particle to a piece of the bore in an empty
        // sub-cell: at most √2 h outside the bore.
        let h = 0.025;
        for &i in &load.particles {
            let r = (p.x0[i].x.powi(2) + p.x0[i].y.powi(2)).sqrt();
            assert!(
                (0.5..0.5 + 2f64.sqrt() * h).contains(&r),
                "{fill:?}: r = {r}"
            );
        }
        if fill == Fill::Clipped {
            // every particle of a sub-cell the bore cuts carries a piece of it, and the only
            // others are the nearest particles to pieces in sub-cells too thinly cut to hold
            // one, whose sub-cells touch the bore (the rule "within h_p of the bore" loaded a
            // second, deeper layer of whole sub-cells behind the cut ones)
            let box_radii = |x: glam::DVec3| {
                let lo = [0, 1].map(|d| (x[d] / h).floor() * h);
                let near = (lo[0].powi(2) + lo[1].powi(2)).sqrt();
                let far = ((lo[0] + h).powi(2) + (lo[1] + h).powi(2)).sqrt();
                (near, far)
            };
            for i in 0..p.len() {
                let (near, far) = box_radii(p.x0[i]);
                let loaded = load.particles.contains(&i);
                if near < 0.5 && far > 0.5 {
                    assert!(loaded, "particle {i} at {:?} of a cut sub-cell", p.x0[i]);
                } else if loaded {
                    assert!(near <= 0.5, "particle {i} at {:?} loaded", p.x0[i]);
                }
            }
        }
        // The cosine ramp: P(0) = 0 (what the first step applies), P(t_ramp/2) = P/2, then P.
        sim.step().unwrap();
        let applied = sim
            .world
            .query::<&SurfacePressureLoads>()
            .iter(&sim.world)
            .next()
            .unwrap()
            .loads[0]
            .applied;
        assert_eq!(applied, 0.0);
        assert_eq!(load.pressure_at(0.0), 0.0);
        assert!(
            load.pressure_at(2.5e-3) > 0.49 * 19.4e6 && load.pressure_at(2.5e-3) < 0.51 * 19.4e6
        );
        assert_eq!(load.pressure_at(5.0e-3), 19.4e6);
    }
}

#[test]
fn the_pressure_load_is_scheduled_only_when_declared() {
    let name = "apply_surface_pressure";
    let listing = |scene: &mpmice_engine::scene::Scene| -> Vec<String> {
        mpmice_systems::setup::build_builder(scene, &ModelRegistry::default())
            .unwrap()
            .listing()
            .into_iter()
            .map(|s| s.name)
            .collect()
    };
    let with = listing(&cylinder());
    assert!(with.iter().any(|n| n.starts_with(name)), "{with:?}");
    for b in builtin::all() {
        let scene = (b.make)();
        if scene.effects.contains(&Effect::SurfacePressure) {
            continue;
        }
        if scene.materials.iter().all(|m| m.model.is_none()) {
            continue;
        }
        let names = listing(&scene);
        assert!(
            !names.iter().any(|n| n.starts_with(name)),
            "{}: {names:?}",
            b.name
        );
    }
    // Loads without the effect, and the effect without loads, are refused by name.
    let mut no_effect = cylinder();
    no_effect.effects.retain(|e| *e != Effect::SurfacePressure);
    let err = no_effect.validate().unwrap_err().to_string();
    assert!(
        err.contains("effects") && err.contains("surface_pressure"),
        "{err}"
    );
    let mut no_loads = cylinder();
    no_loads.loads.clear();
    let err = no_loads.validate().unwrap_err().to_string();
    assert!(err.contains("loads"), "{err}");
}

#[test]
fn bad_pressure_loads_are_rejected_naming_the_field() {
    let bad = |f: &dyn Fn(&mut LoadSpec)| {
        let mut s = cylinder();
        f(&mut s.loads[0]);
        s.validate().err().map(|e| e.to_string())
    };
    let radius = bad(&|l| {
        let LoadSpec::Pressure { radius, .. } = l;
        *radius = -1.0;
    })
    .expect("rejected");
    assert!(radius.contains("loads[0].radius"), "{radius}");
    let ramp = bad(&|l| {
        let LoadSpec::Pressure { ramp_time, .. } = l;
        *ramp_time = f64::NAN;
    })
    .expect("rejected");
    assert!(ramp.contains("loads[0].ramp_time"), "{ramp}");
    let material = bad(&|l| {
        let LoadSpec::Pressure { material, .. } = l;
        *material = 3;
    })
    .expect("rejected");
    assert!(material.contains("loads[0].material"), "{material}");
    // A circle no particle touches: refused at build time.
    let mut s = cylinder();
    let LoadSpec::Pressure { radius, .. } = &mut s.loads[0];
    *radius = 0.3;
    let err = mpmice_systems::setup::build(&s, 1)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("loads[0].radius"), "{err}");
    // From a scene file: the type and the keys are checked.
    let text = cylinder().to_toml().replace("ramp_time", "ramp_tme");
    let err = mpmice_engine::scene::Scene::from_toml(&text)
        .unwrap_err()
        .to_string();
    assert!(err.contains("ramp_tme") || err.contains("loads"), "{err}");
}

#[test]
fn only_a_region_symmetric_about_a_symmetry_face_may_cross_it() {
    // The quarter annulus centred on the corner crosses x = 0 and y = 0 (symmetry): accepted.
    assert!(mpmice_systems::setup::build(&cylinder(), 1).is_ok());
    // Moved off the corner, the part beyond x = 0 is no mirror image: refused by name.
    let mut s = cylinder();
    if let mpmice_engine::scene::Shape::Annulus { center, .. } =
        &mut s.materials[0].regions[0].shape
    {
        center[0] = 0.05;
    }
    let LoadSpec::Pressure { center, .. } = &mut s.loads[0];
    center[0] = 0.05;
    let err = mpmice_systems::setup::build(&s, 1)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("materials[0].regions[0].shape"), "{err}");
}

#[test]
fn the_nodal_bore_force_is_the_pressure_integrated_over_the_quarter_bore() {
    for fill in [Fill::Centre, Fill::Clipped] {
        nodal_bore_force_is_the_integrated_pressure(fill);
    }
}

fn nodal_bore_force_is_the_integrated_pressure(fill: Fill) {
    // At full pressure from t = 0: Σ_i f_ext,i = Σ_p P A_p r̂_p (partition of unity), which
    // must approximate ∫₀^{π/2} P r̂ R dθ = P R (1, 1) per metre of thickness.
    let mut s = cylinder()
        .with_overrides(&["resolution=24".into()])
        .unwrap();
    s.materials[0].fill = fill;
    let LoadSpec::Pressure { ramp_time, .. } = &mut s.loads[0];
    *ramp_time = 0.0;
    let mut sim = mpmice_systems::setup::build(&s, 1).unwrap();
    sim.step().unwrap();
    let nodes = sim
        .world
        .query::<&mpmice_engine::components::NodeFields>()
        .iter(&sim.world)
        .next()
        .unwrap()
        .clone();
    let total = nodes.f_ext.iter().fold(glam::DVec3::ZERO, |a, f| a + *f);
    let expect = 19.4e6 * 0.5;
    let rel = (
        (total.x - expect) / expect,
        (total.y - expect) / expect,
        total.z,
    );
    eprintln!("{fill:?}: Σ f_ext = {total:?}, relative error {rel:?}");
    // A_p ê_p against ∫ n dA over a particle's curved pieces: measured 1.3e-4 (centre rule)
    // and 1.0e-4 (clipped) at 24 cells.
    assert!(
        rel.0.abs() < 2e-4 && rel.1.abs() < 2e-4 && rel.2 == 0.0,
        "{rel:?}"
    );
    // The lattice is symmetric under x ↔ y, and so must the load be.
    assert!((total.x - total.y).abs() < 1e-12 * expect, "{total:?}");
}
