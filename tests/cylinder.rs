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
        // Bore and outer displacements within 1 % of Lamé (measured with the pressure layer:
        // bore −0.48 % at 24 cells, −0.22 % at 48; each arc piece on its sub-cell's particle
        // gave −0.82 %, −0.37 %; the particles within h_p of the bore, built for the centre
        // rule's lattice, gave the clipped layout −1.46 % at 24).
        assert!(s.metric("u_inner_error").abs() < 0.01, "{:?}", s.metrics);
        assert!(s.metric("u_outer_error").abs() < 0.01, "{:?}", s.metrics);
    }
    // Measured E_Σ (clipped, the default): 0.0328 (24), 0.0171 (48) with the pressure layer
    // (0.0400, 0.0231 with each arc piece on its sub-cell's particle); the centre rule's
    // lattice 0.0441, 0.0229 (0.0480, 0.0254).
    let (e24, e48) = (coarse.metric("stress_error"), fine.metric("stress_error"));
    assert!(e24 < 0.05, "E_Σ(24) = {e24}");
    // First order or close to it: E(48)/E(24) < 2^(−0.7) (measured 0.52, order 0.94).
    assert!(
        e48 < e24 * 2f64.powf(-0.7),
        "E_Σ(24) = {e24}, E_Σ(48) = {e48}"
    );
    assert!(fine.metric("stress_error_rtheta") < coarse.metric("stress_error_rtheta"));
    assert!(fine.metric("pressure_error") < coarse.metric("pressure_error"));
}

/// No stress spikes at the sliver particles the bore cuts from sub-cells (issue #8): the
/// clipped twin's largest pointwise error and its L2 error are no worse than the centre rule's
/// at 24 and 48 cells, and the largest is below a bound. Each arc piece carried whole by its
/// sub-cell's particle loaded a sliver of 2.7 % of a particle's volume with an arc of h_p, and
/// stress_error_max was 2.27 (24) and 5.83 (48) against the centre rule's 0.59 and 0.61
/// (stress_error_l2 0.118 and 0.144 against 0.084 and 0.053). Measured with the pressure
/// layer: clipped max 0.39, 0.37 and L2 0.049, 0.029; centre max 0.66, 0.61 and L2 0.076,
/// 0.045.
#[test]
fn clipped_twin_has_no_stress_spikes_at_slivers() {
    for resolution in [24, 48] {
        let errors = |fill: &str| {
            let s = run_with(&[
                format!("resolution={resolution}"),
                format!("materials.0.fill={fill}"),
            ]);
            (s.metric("stress_error_max"), s.metric("stress_error_l2"))
        };
        let (clipped, centre) = (errors("clipped"), errors("centre"));
        eprintln!("{resolution} cells: (max, L2) clipped {clipped:?}, centre {centre:?}");
        assert!(
            clipped.0 <= centre.0,
            "{resolution}: {clipped:?} {centre:?}"
        );
        assert!(
            clipped.1 <= centre.1,
            "{resolution}: {clipped:?} {centre:?}"
        );
        assert!(
            clipped.0 < 0.6,
            "{resolution}: stress_error_max {}",
            clipped.0
        );
    }
}

/// Linear shape functions on the twin (its particles never cross a cell): with the bore load
/// accelerating light nodes by the same rule as the internal force (as if they had the
/// light-node mass), E_Σ at 48 cells is no worse than uGIMP's; while the load skipped the
/// nodes below 10 % of a full node's mass it was 3 % worse (0.02654 against 0.02569, centre
/// rule). Measured with the clipped layout and the pressure layer: 0.01625 against 0.01713
/// (0.02032 against 0.02312 with each arc piece on its sub-cell's particle).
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
fn the_bore_load_layer_integrates_the_pressure() {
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
        // The layer Λ of depth δ = h_p = 0.025 m (24 cells over 1.2 m, 2 particles per cell)
        // behind the quarter bore R = 0.5 m, slab 1 m thick, p/P = (1 − s)²:
        // ∫_Λ −∇p/P dA = (R + δ/3)(1, 1) and ∫_Λ p/P dA = (π/2) δ (R/3 + δ/12), each sample
        // carrying its polar cell's exact integrals.
        let (r, h) = (0.5, 0.025);
        assert!((load.depth - h).abs() < 1e-15, "δ = {}", load.depth);
        let b: glam::DVec3 = load.body_force.iter().sum();
        let b_exact = r + h / 3.0;
        assert!(
            ((b.x - b_exact) / b_exact).abs() < 1e-12 && (b.x - b.y).abs() < 1e-12,
            "{fill:?}: Σ B_p = {b:?}"
        );
        let pi: f64 = load.pressure_volume.iter().sum();
        let pi_exact = std::f64::consts::FRAC_PI_2 * h * (r / 3.0 + h / 12.0);
        eprintln!(
            "{fill:?}: Σ B_p/(R + δ/3) − 1 = {:.2e}, Σ Π_p/exact − 1 = {:.2e}",
            b.x / b_exact - 1.0,
            pi / pi_exact - 1.0
        );
        assert!(
            ((pi - pi_exact) / pi_exact).abs() < 1e-12,
            "{fill:?}: Σ Π_p = {pi}, exact {pi_exact}"
        );
        assert!(load.pressure_volume.iter().all(|a| *a > 0.0));
        let p = {
            let mut qp = sim.world.query::<&mpmice_engine::components::Particles>();
            qp.iter(&sim.world).next().unwrap().clone()
        };
        // Layer particles: those of the sub-cells that meet Λ, or the nearest particle to a
        // sample in an empty sub-cell: at most δ + √2 h outside the bore.
        for &i in &load.particles {
            let rho = (p.x0[i].x.powi(2) + p.x0[i].y.powi(2)).sqrt();
            assert!(
                (r..r + h + 2f64.sqrt() * h).contains(&rho),
                "{fill:?}: r = {rho}"
            );
        }
        if fill == Fill::Clipped {
            // every particle of a sub-cell the bore cuts is in the layer, and the others are
            // of sub-cells that reach into it (|x| < R + δ at their nearest corner)
            let box_radii = |x: glam::DVec3| {
                let lo = [0, 1].map(|d| (x[d] / h).floor() * h);
                let near = (lo[0].powi(2) + lo[1].powi(2)).sqrt();
                let far = ((lo[0] + h).powi(2) + (lo[1] + h).powi(2)).sqrt();
                (near, far)
            };
            for i in 0..p.len() {
                let (near, far) = box_radii(p.x0[i]);
                let loaded = load.particles.contains(&i);
                if near < r && far > r {
                    assert!(loaded, "particle {i} at {:?} of a cut sub-cell", p.x0[i]);
                } else if loaded {
                    assert!(near < r + h, "particle {i} at {:?} loaded", p.x0[i]);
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
    // At full pressure from t = 0: Σ_i f_ext,i = Σ_p P B_p (partition of unity; the
    // pressure term Σ_i ∇S_ip vanishes), which must approximate the layer's body force
    // ∫_Λ −∇p dA = P (R + δ/3)(1, 1) per metre of thickness: the bore's ∫₀^{π/2} P r̂ R dθ =
    // P R (1, 1) plus the pressure P δ/3 on the layer's ends, normal to the symmetry planes,
    // whose condition takes it out of v* (δ = h_p = 0.025 m at 24 cells).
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
    let expect = 19.4e6 * (0.5 + 0.025 / 3.0);
    let rel = (
        (total.x - expect) / expect,
        (total.y - expect) / expect,
        total.z,
    );
    eprintln!("{fill:?}: Σ f_ext = {total:?}, relative error {rel:?}");
    // The layer's integrals are exact (each arc piece's A_p ê_p on one particle gave
    // 1.3e-4 centre rule, 1.0e-4 clipped, at 24 cells).
    assert!(
        rel.0.abs() < 1e-12 && rel.1.abs() < 1e-12 && rel.2 == 0.0,
        "{rel:?}"
    );
    // The lattice is symmetric under x ↔ y, and so must the load be.
    assert!((total.x - total.y).abs() < 1e-12 * expect, "{total:?}");
}
