//! Structure-of-arrays data of the multi-material state (paper §2.1: every material, solid or
//! fluid, is defined over the whole grid; solids also carry particles — their "dual
//! representation", §2.4).
//!
//! Each material is one bevy entity. Its data are components holding one `Vec` per field:
//! [`Particles`] (solids only), [`NodeFields`] (solids only: the MPM grid fields of that
//! material), [`CellFields`] (every material: the cell-centred multi-field state). Fields shared
//! by all materials (equilibrium pressure, pressure, ...) are the resource [`SharedCells`].
//! There is never an entity per particle, node or cell.

use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// Whether a material is advanced as a solid (MPM particles) or a fluid (ICE cells).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Lagrangian particles + MPM grid (paper §2.3).
    Solid,
    /// Eulerian cell-centred fields (paper §2.2).
    Fluid,
}

/// Identity of a material entity.
#[derive(Component, Clone, Debug, Serialize, Deserialize)]
pub struct Material {
    /// Index 0..N−1 in scene order (the order of exchange coefficients).
    pub index: usize,
    /// Name from the scene.
    pub name: String,
    /// Solid or fluid.
    pub phase: Phase,
    /// Reference (initial) micro-density ρ₀ (kg/m³).
    pub density: f64,
    /// Specific heat at constant volume c_v (J/(kg·K)).
    pub specific_heat: f64,
}

/// Particle columns of one solid material (MPM, paper Eqs. 5–10).
///
/// Units: x (m), v (m/s), mass (kg), vol (m³), stress (Pa, Cauchy, tension positive),
/// temperature (K), pressure (Pa, the fluid pressure seen by the particle, gauge w.r.t.
/// the reference pressure).
#[derive(Component, Clone, Debug, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Current position x_p.
    pub x: Vec<DVec3>,
    /// Velocity v_p.
    pub v: Vec<DVec3>,
    /// Mass m_p (constant without phase change).
    pub mass: Vec<f64>,
    /// Current volume V_p = V_p⁰·det F_p.
    pub vol: Vec<f64>,
    /// Initial volume V_p⁰.
    pub vol0: Vec<f64>,
    /// Deformation gradient F_p.
    pub def_grad: Vec<DMat3>,
    /// Cauchy stress σ_p.
    pub stress: Vec<DMat3>,
    /// Velocity gradient L_p = Σ_i v_i ⊗ ∇S_ip of the last step (empty unless a model of
    /// this material asks for it, see [`ParticleLayout::store_vel_grad`]).
    pub vel_grad: Vec<DMat3>,
    /// Reference (initial) position X_p, for analysis against exact solutions.
    pub x0: Vec<DVec3>,
    /// Temperature T_p.
    pub temp: Vec<f64>,
    /// Fluid pressure at the particle (gauge), used by the coupled internal force; empty for
    /// MPM-only scenes.
    pub pressure: Vec<f64>,
    /// Stable particle id (0-based, in creation order).
    pub id: Vec<u32>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the material has no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Append one particle at rest state (F = I, σ = 0).
    pub fn push(&mut self, x: DVec3, v: DVec3, mass: f64, vol: f64, temp: f64) {
        let id = self.x.len() as u32;
        self.x.push(x);
        self.v.push(v);
        self.mass.push(mass);
        self.vol.push(vol);
        self.vol0.push(vol);
        self.def_grad.push(DMat3::IDENTITY);
        self.stress.push(DMat3::ZERO);
        self.x0.push(x);
        self.temp.push(temp);
        self.id.push(id);
    }
}

/// Per-material particle-layout constants.
#[derive(Component, Clone, Debug, Serialize, Deserialize)]
pub struct ParticleLayout {
    /// Half-width of a particle's domain per axis (uGIMP keeps it at its initial value:
    /// dx/(2·particles per cell)); zero on inactive axes.
    pub half_width: DVec3,
    /// Whether the G2P step must store L_p for the constitutive model.
    pub store_vel_grad: bool,
}

/// MPM grid fields of one solid material at the nodes (paper Eqs. 5–8).
#[derive(Component, Clone, Debug, Default, Serialize, Deserialize)]
pub struct NodeFields {
    /// Lumped nodal mass m_i = Σ_p S_ip m_p (kg).
    pub mass: Vec<f64>,
    /// Nodal velocity after P2G, v_i = Σ_p S_ip m_p v_p / m_i, with velocity BCs (m/s).
    pub vel: Vec<DVec3>,
    /// Time-advanced nodal velocity v*_i = v_i + Δt a_i, with BCs (m/s).
    pub vel_new: Vec<DVec3>,
    /// Nodal acceleration a_i (m/s²).
    pub acc: Vec<DVec3>,
    /// Internal force f^int_i = −Σ_p V_p σ_p ∇S_ip (N).
    pub f_int: Vec<DVec3>,
    /// External force f^ext_i (N).
    pub f_ext: Vec<DVec3>,
}

impl NodeFields {
    /// Zeroed fields for `n` nodes.
    pub fn new(n: usize) -> Self {
        Self {
            mass: vec![0.0; n],
            vel: vec![DVec3::ZERO; n],
            vel_new: vec![DVec3::ZERO; n],
            acc: vec![DVec3::ZERO; n],
            f_int: vec![DVec3::ZERO; n],
            f_ext: vec![DVec3::ZERO; n],
        }
    }
}

/// Cell-centred multi-field state of one material (paper §2.2, Eqs. 1–4).
///
/// Every material has these; for a solid they are the Eulerian image of its particles.
#[derive(Component, Clone, Debug, Default, Serialize, Deserialize)]
pub struct CellFields {
    /// Cell mass M = ρ̄V (kg).
    pub mass: Vec<f64>,
    /// Velocity u (m/s).
    pub vel: Vec<DVec3>,
    /// Temperature T (K).
    pub temp: Vec<f64>,
    /// Specific volume v = 1/ρ_micro (m³/kg).
    pub sp_vol: Vec<f64>,
    /// Volume fraction θ.
    pub vol_frac: Vec<f64>,
    /// Micro (true) density ρ (kg/m³).
    pub rho_micro: Vec<f64>,
    /// Sound speed c (m/s).
    pub sound_speed: Vec<f64>,
    /// Compressibility κ = v/c² (1/Pa).
    pub kappa: Vec<f64>,
}

impl CellFields {
    /// Zeroed fields for `n` cells.
    pub fn new(n: usize) -> Self {
        Self {
            mass: vec![0.0; n],
            vel: vec![DVec3::ZERO; n],
            temp: vec![0.0; n],
            sp_vol: vec![0.0; n],
            vol_frac: vec![0.0; n],
            rho_micro: vec![0.0; n],
            sound_speed: vec![0.0; n],
            kappa: vec![0.0; n],
        }
    }
}

/// Cell fields shared by all materials.
#[derive(Resource, Clone, Debug, Default, Serialize, Deserialize)]
pub struct SharedCells {
    /// Equilibrium pressure p_eq (step 2), Pa.
    pub press_eq: Vec<f64>,
    /// Time-advanced pressure P = p_eq + ΔP (step 5), Pa.
    pub press: Vec<f64>,
    /// Pressure increment ΔP (step 5), Pa.
    pub del_press: Vec<f64>,
    /// Newton iterations used by the equilibration in each cell (diagnostic).
    pub press_eq_iters: Vec<u32>,
}

impl SharedCells {
    /// Fields for `n` cells, pressures set to `p0`.
    pub fn new(n: usize, p0: f64) -> Self {
        Self {
            press_eq: vec![p0; n],
            press: vec![p0; n],
            del_press: vec![0.0; n],
            press_eq_iters: vec![0; n],
        }
    }
}
