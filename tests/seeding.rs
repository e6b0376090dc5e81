//! Seeding a solid's particles (`systems::seeding`): the clipped fill carries a curved body's
//! exact volume, mass and centroid where the reference's centre rule makes a staircase;
//! bodies on the lattice seed bit for bit as before; the fluids fill what the clipped
//! particles leave (Σθ = 1); only solids take a fill rule.

use glam::DVec3;
use mpmice_engine::components::Particles;
use mpmice_engine::scene::{Fill, Scene};
use mpmice_scenarios::builtin;
use mpmice_systems::setup::{build, seed_particles};
use std::f64::consts::FRAC_PI_4;

fn scene(name: &str, overrides: &[&str]) -> Scene {
    let s = (builtin::find(name).expect("registered").make)();
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    s.with_overrides(&o).expect("valid overrides")
}

fn seeded(mut s: Scene, fill: Fill) -> Particles {
    s.materials[0].fill = fill;
    seed_particles(&s, 0, &s.grid()).expect("seeds")
}

/// (area, first moment Σ V_p x_p) of the particles (2D: V_p is an area).
fn area_and_moment(p: &Particles) -> (f64, DVec3) {
    let area: f64 = p.vol.iter().sum();
    let moment = p.x.iter().zip(&p.vol).map(|(x, v)| *x * *v).sum();
    (area, moment)
}

#[test]
fn clipped_fill_seeds_the_quarter_annulus_exact_area_mass_and_centroid() {
    // quarter annulus 0.5 ≤ r < 1: A = π/4 (r_o² − r_i²), ∫x dA = ∫y dA = (r_o³ − r_i³)/3
    let (ri, ro) = (0.5, 1.0);
    let area = FRAC_PI_4 * (ro * ro - ri * ri);
    let moment = (ro * ro * ro - ri * ri * ri) / 3.0;
    for n in [24, 48] {
        let s = scene("cylinder", &[&format!("resolution={n}")]);
        let rho = s.materials[0].density;
        let centre = seeded(s.clone(), Fill::Centre);
        let clipped = seeded(s, Fill::Clipped);
        let (a0, m0) = area_and_moment(&centre);
        let (a1, m1) = area_and_moment(&clipped);
        let mass: f64 = clipped.mass.iter().sum();
        eprintln!(
            "{n} cells: area error centre {:.2e}, clipped {:.2e}; x-moment error centre {:.2e}, clipped {:.2e}",
            a0 / area - 1.0,
            a1 / area - 1.0,
            m0.x / moment - 1.0,
            m1.x / moment - 1.0
        );
        // the staircase misses the area by more than the tolerance (measured −2.6e-3 at 24
        // cells, 2.9e-4 at 48; clipped 1.9e-5 and 1.5e-5)
        assert!((a0 / area - 1.0).abs() > 5e-5, "centre rule {a0} vs {area}");
        assert!((a1 / area - 1.0).abs() < 5e-5, "clipped {a1} vs {area}");
        assert!((mass / (rho * area) - 1.0).abs() < 5e-5, "mass {mass}");
        for d in 0..2 {
            assert!(
                (m1[d] / moment - 1.0).abs() < 5e-5,
                "moment {m1:?} vs {moment}"
            );
        }
        // every particle lies in the annulus and has a share of its sub-cell in (0, 1]
        let full = centre.vol[0];
        for (x, v) in clipped.x.iter().zip(&clipped.vol) {
            let r = x.truncate().length();
            assert!((ri - 1e-3..ro + 1e-3).contains(&r), "r = {r}");
            assert!(*v > 0.0 && *v <= full, "V_p = {v}");
        }
        assert!(clipped.len() > centre.len());
    }
}

#[test]
fn clipped_fill_leaves_a_body_on_the_lattice_bit_for_bit() {
    // boxes whose faces lie on sub-cell faces: no sub-cell is cut
    for name in [
        "bench-block",
        "vibrating-bar",
        "rayleigh-plate",
        "solid-translation",
    ] {
        let s = scene(name, &[]);
        let (a, b) = (seeded(s.clone(), Fill::Centre), seeded(s, Fill::Clipped));
        assert!(!a.is_empty(), "{name}");
        assert_eq!(a.x, b.x, "{name}");
        assert_eq!(a.mass, b.mass, "{name}");
        assert_eq!(a.vol, b.vol, "{name}");
        assert_eq!(a.v, b.v, "{name}");
    }
}

#[test]
fn clipped_fill_gets_a_box_off_the_lattice_closer_to_its_area() {
    // elastic-drop's block [0.35, 0.65] × [0.4, 0.7] on h_p = 1/64: the centre rule seeds a
    // 20 × 19-particle block (0.3125 × 0.296875 = 0.0928 against 0.09); the clipped fill is off by
    // the sampling of its straight edges only (≤ 1/32 of a sub-cell width per edge)
    let s = scene("elastic-drop", &[]);
    let area = 0.3 * 0.3;
    let (a0, _) = area_and_moment(&seeded(s.clone(), Fill::Centre));
    let (a1, m1) = area_and_moment(&seeded(s.clone(), Fill::Clipped));
    eprintln!(
        "box: area error centre {:.2e}, clipped {:.2e}",
        a0 / area - 1.0,
        a1 / area - 1.0
    );
    let h = 1.0 / 64.0;
    assert!((a0 / area - 1.0).abs() > 0.03);
    assert!((a1 - area).abs() < 4.0 * 0.3 * h / 32.0, "clipped {a1}");
    // centroid at the box's centre (0.5, 0.55) to the same sampling
    let c = m1 / a1;
    eprintln!("centroid {c:?}");
    assert!(
        (c.x - 0.5).abs() < h / 32.0 && (c.y - 0.55).abs() < h / 32.0,
        "{c:?}"
    );
}

#[test]
fn fluids_fill_what_the_clipped_particles_leave() {
    // the coupled cylinder (clipped bore and outer surface) and a steel disk in air: setup
    // checks Σθ = 1 in every cell and refuses the scene otherwise
    for (name, o) in [
        ("cylinder", "resolution=24"),
        ("steel-disk-in-air", "end_time=1e-5"),
    ] {
        let mut s = scene(name, &[o]);
        s.materials[0].fill = Fill::Clipped;
        assert!(build(&s, 1).is_ok(), "{name}");
    }
}

#[test]
fn a_disk_seeded_clipped_has_its_exact_area() {
    let s = scene("steel-disk-in-air", &[]);
    let (center, radius) = match &s.materials[0].regions[0].shape {
        mpmice_engine::scene::Shape::Sphere { center, radius } => (*center, *radius),
        other => panic!("a disk, got {other:?}"),
    };
    let area = std::f64::consts::PI * radius * radius;
    let (a0, _) = area_and_moment(&seeded(s.clone(), Fill::Centre));
    let (a1, m1) = area_and_moment(&seeded(s, Fill::Clipped));
    eprintln!(
        "disk: area error centre {:.2e}, clipped {:.2e}",
        a0 / area - 1.0,
        a1 / area - 1.0
    );
    // measured: centre rule 1.8e-2, clipped 1.5e-4
    assert!((a0 / area - 1.0).abs() > 1e-3);
    assert!((a1 / area - 1.0).abs() < 1e-3);
    // centroid at the disk's centre
    for d in 0..2 {
        assert!((m1[d] / a1 - center[d]).abs() < 1e-6 * radius, "{m1:?}");
    }
}

#[test]
fn only_a_solid_takes_a_fill_rule() {
    let mut s = scene("cylinder", &["resolution=24"]);
    s.materials[1].fill = Fill::Clipped;
    let err = format!("{}", build(&s, 1).err().expect("refused"));
    assert!(err.contains("materials[1].fill"), "{err}");
    // and in a scene file
    let toml = scene("cylinder", &["materials.0.fill=clipped"]).to_toml();
    assert!(toml.contains("fill = \"clipped\""), "{toml}");
    assert!(Scene::from_toml(&toml).is_ok());
    assert!(Scene::from_toml(&toml.replace("fill = \"clipped\"", "fill = \"exact\"")).is_err());
}

#[test]
fn a_sphere_seeded_clipped_in_3d_has_its_exact_volume_and_fills_its_cells() {
    // steel-disk-in-air as a sphere in a 12³ box (8³ samples per cut sub-cell)
    let mut s = scene(
        "steel-disk-in-air",
        &[
            "dimension=3",
            "resolution=12",
            "domain.upper=[1.0, 1.0, 1.0]",
            "end_time=2e-4",
        ],
    );
    let radius = match &s.materials[0].regions[0].shape {
        mpmice_engine::scene::Shape::Sphere { radius, .. } => *radius,
        other => panic!("a sphere, got {other:?}"),
    };
    // centred on the z = 0 symmetry face: the domain holds half of it
    let volume = 2.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let v0: f64 = seeded(s.clone(), Fill::Centre).vol.iter().sum();
    let v1: f64 = seeded(s.clone(), Fill::Clipped).vol.iter().sum();
    eprintln!(
        "sphere: volume error centre {:.2e}, clipped {:.2e}",
        v0 / volume - 1.0,
        v1 / volume - 1.0
    );
    // measured: centre rule +3.6e-2
    assert!((v0 / volume - 1.0).abs() > 1e-3);
    assert!((v1 / volume - 1.0).abs() < 1e-3);
    s.materials[0].fill = Fill::Clipped;
    assert!(build(&s, 1).is_ok());
}

#[test]
fn both_cylinders_seed_clipped_and_give_the_centre_rule_on_request() {
    // issue #8: the cylinder and its MPM twin default to the clipped layout; the reference's
    // centre rule is one override away and seeds as `Fill::Centre` does
    for name in ["cylinder", "cylinder-mpm"] {
        let s = scene(name, &["resolution=24"]);
        assert_eq!(s.materials[0].fill, Fill::Clipped, "{name}");
        let default = seed_particles(&s, 0, &s.grid()).expect("seeds");
        assert_eq!(default.x, seeded(s.clone(), Fill::Clipped).x, "{name}");
        let centre = scene(name, &["resolution=24", "materials.0.fill=centre"]);
        assert_eq!(centre.materials[0].fill, Fill::Centre, "{name}");
        let p = seed_particles(&centre, 0, &centre.grid()).expect("seeds");
        assert_eq!(p.vol, seeded(s, Fill::Centre).vol, "{name}");
    }
}
