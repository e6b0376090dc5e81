//! Analyses of the MPM scenes: the vibrating bar against its exact solution, the colliding
//! disks (rebound and energy), the elastic drop (health and mass).

use super::Analysis;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::SimClock;
use mpmice_engine::scene::Scene;
use mpmice_systems::models::StrainEnergyProbe;
use serde::Deserialize;
use serde_json::{Map, Value, json};

fn particles(world: &World) -> Vec<&Particles> {
    let mut out = Vec::new();
    for e in world.iter_entities() {
        if let Some(p) = e.get::<Particles>() {
            out.push(p);
        }
    }
    out
}

/// Kinetic energy Σ ½ m v² and strain energy Σ V⁰ ψ(F) of all solid materials (J).
pub fn solid_energies(world: &World) -> (f64, f64) {
    let (mut kin, mut strain) = (0.0, 0.0);
    for e in world.iter_entities() {
        if let Some(p) = e.get::<Particles>() {
            kin +=
                mpmice_engine::par::sum_by(p.len(), |i| 0.5 * p.mass[i] * p.v[i].length_squared());
            if let Some(probe) = e.get::<StrainEnergyProbe>() {
                strain += (probe.0)(world, e.id()).unwrap_or(0.0);
            }
        }
    }
    (kin, strain)
}

/// Parameters of [`VibratingBar`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibratingBarParams {
    /// Velocity amplitude v0 (m/s).
    pub amplitude: f64,
    /// β (1/m).
    pub wavenumber: f64,
    /// ω (1/s).
    pub omega: f64,
    /// Number of sample times over the run (plus t = 0).
    pub samples: usize,
}

/// RMS over particles and sample times of |v_p − v0 cos(ωt) sin(βX_p)|/v0.
pub struct VibratingBar {
    p: VibratingBarParams,
    end_time: f64,
    next: usize,
    sum_sq: f64,
    count: usize,
    max_err: f64,
}

impl VibratingBar {
    /// From the scene's analysis table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: VibratingBarParams = super::params(scene)?;
        if p.samples == 0 {
            return Err(SceneError::new("analysis.samples", "must be ≥ 1"));
        }
        Ok(Self {
            p,
            end_time: scene.end_time,
            next: 0,
            sum_sq: 0.0,
            count: 0,
            max_err: 0.0,
        })
    }
}

impl Analysis for VibratingBar {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(&self.next, &self.sum_sq, &self.count, &self.max_err))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (next, sum_sq, count, max_err): (usize, f64, usize, f64) = super::decode_state(bytes)?;
        self.next = next;
        self.sum_sq = sum_sq;
        self.count = count;
        self.max_err = max_err;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let t = world.resource::<SimClock>().time;
        let due = self.next as f64 * self.end_time / self.p.samples as f64;
        if self.next > self.p.samples || t < due * (1.0 - 1e-12) {
            return;
        }
        self.next += 1;
        let (v0, b, w) = (self.p.amplitude, self.p.wavenumber, self.p.omega);
        for p in particles(world) {
            for i in 0..p.len() {
                let exact = v0 * (w * t).cos() * (b * p.x0[i].x).sin();
                let e = (p.v[i].x - exact) / v0;
                self.sum_sq += e * e;
                self.max_err = self.max_err.max(e.abs());
                self.count += 1;
            }
        }
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let rms = if self.count > 0 {
            (self.sum_sq / self.count as f64).sqrt()
        } else {
            f64::NAN
        };
        m.insert("velocity_error".into(), json!(rms));
        m.insert("velocity_error_max".into(), json!(self.max_err));
        m.insert("samples".into(), json!(self.next));
        m
    }
}

/// Parameters of [`CollidingDisks`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollidingDisksParams {
    /// Initial centre of disk A (m).
    pub center_a: [f64; 2],
    /// Initial centre of disk B (m).
    pub center_b: [f64; 2],
    /// Disk radius (m).
    pub radius: f64,
}

/// Tracks both disks' centres of mass and velocities and the total (kinetic + strain) energy.
pub struct CollidingDisks {
    p: CollidingDisksParams,
    in_a: Vec<bool>,
    e0: f64,
    e_last: f64,
    max_energy_dev: f64,
    min_gap: f64,
    t_min_gap: f64,
    v_a0: DVec3,
    last: Option<(DVec3, DVec3, DVec3, DVec3)>,
    dx: f64,
}

impl CollidingDisks {
    /// From the scene's analysis table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: CollidingDisksParams = super::params(scene)?;
        let dx = scene.grid().dx.x;
        Ok(Self {
            p,
            in_a: Vec::new(),
            e0: f64::NAN,
            e_last: f64::NAN,
            max_energy_dev: 0.0,
            min_gap: f64::INFINITY,
            t_min_gap: 0.0,
            v_a0: DVec3::ZERO,
            last: None,
            dx,
        })
    }

    /// (x_A, v_A, x_B, v_B): centres of mass and their velocities.
    fn com(&mut self, p: &Particles) -> (DVec3, DVec3, DVec3, DVec3) {
        if self.in_a.len() != p.len() {
            let a = DVec3::new(self.p.center_a[0], self.p.center_a[1], 0.0);
            let b = DVec3::new(self.p.center_b[0], self.p.center_b[1], 0.0);
            let flat = |x: DVec3| DVec3::new(x.x, x.y, 0.0);
            self.in_a =
                p.x0.iter()
                    .map(|&x| flat(x).distance(a) < flat(x).distance(b))
                    .collect();
        }
        let mut s = [(0.0, DVec3::ZERO, DVec3::ZERO); 2];
        for i in 0..p.len() {
            let k = usize::from(!self.in_a[i]);
            s[k].0 += p.mass[i];
            s[k].1 += p.mass[i] * p.x[i];
            s[k].2 += p.mass[i] * p.v[i];
        }
        (
            s[0].1 / s[0].0,
            s[0].2 / s[0].0,
            s[1].1 / s[1].0,
            s[1].2 / s[1].0,
        )
    }
}

/// What [`CollidingDisks`] has observed, as a checkpoint carries it.
type DisksState = (
    Vec<bool>,
    f64,
    f64,
    f64,
    f64,
    f64,
    DVec3,
    Option<(DVec3, DVec3, DVec3, DVec3)>,
    f64,
);

impl Analysis for CollidingDisks {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            &self.in_a,
            &self.e0,
            &self.e_last,
            &self.max_energy_dev,
            &self.min_gap,
            &self.t_min_gap,
            &self.v_a0,
            &self.last,
            &self.dx,
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (in_a, e0, e_last, max_energy_dev, min_gap, t_min_gap, v_a0, last, dx): DisksState =
            super::decode_state(bytes)?;
        self.in_a = in_a;
        self.e0 = e0;
        self.e_last = e_last;
        self.max_energy_dev = max_energy_dev;
        self.min_gap = min_gap;
        self.t_min_gap = t_min_gap;
        self.v_a0 = v_a0;
        self.last = last;
        self.dx = dx;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let t = world.resource::<SimClock>().time;
        let Some(p) = particles(world).into_iter().next() else {
            return;
        };
        let (xa, va, xb, vb) = self.com(p);
        let (kin, strain) = solid_energies(world);
        let e = kin + strain;
        if self.e0.is_nan() {
            self.e0 = e;
            self.v_a0 = va;
        }
        self.e_last = e;
        self.max_energy_dev = self.max_energy_dev.max(((e - self.e0) / self.e0).abs());
        let gap = xa.distance(xb) - 2.0 * self.p.radius;
        if gap < self.min_gap {
            self.min_gap = gap;
            self.t_min_gap = t;
        }
        self.last = Some((xa, va, xb, vb));
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let (xa, va, xb, vb) = self.last.unwrap_or_default();
        let sep_dir = (xb - xa).normalize_or_zero();
        let separating_speed = (vb - va).dot(sep_dir);
        let reversed = va.dot(self.v_a0) < 0.0;
        // Touch: the centres came within 2R plus one cell (the grid transmits contact when
        // particles of both disks share nodes).
        let touched = self.min_gap < 1.5 * self.dx;
        let rebound = touched && reversed && separating_speed > 0.0;
        m.insert(
            "energy_relative_change".into(),
            json!((self.e_last - self.e0) / self.e0),
        );
        m.insert("energy_max_deviation".into(), json!(self.max_energy_dev));
        m.insert("rebounded".into(), json!(rebound));
        m.insert("min_gap".into(), json!(self.min_gap));
        m.insert("time_of_min_gap".into(), json!(self.t_min_gap));
        m.insert("separating_speed".into(), json!(separating_speed));
        m.insert("final_velocity_a".into(), json!([va.x, va.y]));
        m.insert(
            "velocity_ratio".into(),
            json!(-va.dot(self.v_a0) / self.v_a0.length_squared()),
        );
        m
    }
}

/// Minimum J, maximum speed, particle and grid mass conservation of all solids.
#[derive(Default)]
pub struct SolidHealth {
    m0: f64,
    m_last: f64,
    min_j: f64,
    max_speed: f64,
    max_grid_mass_error: f64,
    started: bool,
}

impl SolidHealth {
    /// A fresh tracker.
    pub fn new() -> Self {
        Self {
            min_j: f64::INFINITY,
            ..Default::default()
        }
    }
}

impl Analysis for SolidHealth {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            &self.m0,
            &self.m_last,
            &self.min_j,
            &self.max_speed,
            &self.max_grid_mass_error,
            &self.started,
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (m0, m_last, min_j, max_speed, max_grid_mass_error, started): (
            f64,
            f64,
            f64,
            f64,
            f64,
            bool,
        ) = super::decode_state(bytes)?;
        self.m0 = m0;
        self.m_last = m_last;
        self.min_j = min_j;
        self.max_speed = max_speed;
        self.max_grid_mass_error = max_grid_mass_error;
        self.started = started;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let mut m = 0.0;
        for e in world.iter_entities() {
            let Some(p) = e.get::<Particles>() else {
                continue;
            };
            let mp = mpmice_engine::par::sum_by(p.len(), |i| p.mass[i]);
            m += mp;
            for i in 0..p.len() {
                self.min_j = self.min_j.min(p.def_grad[i].determinant());
                self.max_speed = self.max_speed.max(p.v[i].length());
            }
            if self.started
                && let Some(n) = e.get::<NodeFields>()
            {
                // Σ_i m_i = Σ_p m_p Σ_i S_ip = Σ_p m_p (partition of unity), at the last P2G.
                let mi = mpmice_engine::par::sum_by(n.mass.len(), |i| n.mass[i]);
                self.max_grid_mass_error = self.max_grid_mass_error.max(((mi - mp) / mp).abs());
            }
        }
        if !self.started {
            self.m0 = m;
            self.started = true;
        }
        self.m_last = m;
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("min_J".into(), json!(self.min_j));
        m.insert("max_speed".into(), json!(self.max_speed));
        m.insert(
            "mass_change".into(),
            json!((self.m_last - self.m0) / self.m0),
        );
        m.insert(
            "grid_mass_relative_error".into(),
            json!(self.max_grid_mass_error),
        );
        m
    }
}
