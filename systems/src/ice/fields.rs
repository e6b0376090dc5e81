//! ICE-only data: per-material face velocities, Lagrangian cell values and advection scratch
//! (components on the material entity), the scene constants of the ICE pipeline and the
//! cell-wide work arrays (resources), and the row layout the loops iterate over.

use crate::eos::MaterialEos;
use crate::ice::MAX_MATERIALS;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::grid::Grid;

/// Normal velocity on the cell faces of one material (steps 3, 5, 12), m/s.
///
/// `vel[d][c]` is the velocity on the face between cell `c − e_d` and cell `c` (so it is
/// indexed by the cell on its upper side); faces exist for upper-side storage index
/// `1..=n_d+1` along `d` (both domain-boundary faces included) and interior indices on the
/// other axes. Arrays of inactive axes are empty.
#[derive(Component, Clone, Debug, Default)]
pub struct FaceVelocity {
    /// Per axis.
    pub vel: [Vec<f64>; 3],
}

impl FaceVelocity {
    /// Zeroed face velocities for the active axes of `grid` (empty on inactive ones).
    pub fn zeroed(grid: &Grid) -> Self {
        let n = grid.num_cells();
        Self {
            vel: [0, 1, 2].map(|d| {
                if grid.active(d) {
                    vec![0.0; n]
                } else {
                    Vec::new()
                }
            }),
        }
    }
}

/// Lagrangian (after sources and exchange, before advection) cell state of one material,
/// in primitive form: M_L (kg), u_L = p_L/M_L (m/s), T_L = E_L/(M_L c_v) (K) and
/// v_L = (Mv)_L/M_L (m³/kg). Steps 8–12.
#[derive(Component, Clone, Debug, Default)]
pub struct LagrangianCells {
    /// M_L.
    pub mass: Vec<f64>,
    /// u_L.
    pub vel: Vec<DVec3>,
    /// T_L.
    pub temp: Vec<f64>,
    /// v_L.
    pub sp_vol: Vec<f64>,
}

impl LagrangianCells {
    /// Zeroed Lagrangian state for `n` cells.
    pub fn new(n: usize) -> Self {
        Self {
            mass: vec![0.0; n],
            vel: vec![DVec3::ZERO; n],
            temp: vec![0.0; n],
            sp_vol: vec![0.0; n],
        }
    }
}

/// Largest number of advected primitive quantities: M, T, v, k = ½|u|², u_x, u_y, u_z.
/// A step on a D-dimensional grid packs and advects only the first 4 + D of them (the
/// velocity components along unresolved axes are zero in every cell) unless one of those
/// components is not zero somewhere; then all 7.
pub const NQ: usize = 7;

/// Work arrays of the advection (step 12) of one fluid material.
#[derive(Component, Clone, Debug, Default)]
pub struct AdvectionScratch {
    /// The rows of limited gradients and face fluxes of each parallel piece of the flux pass
    /// (see `advect`).
    pub pieces: Vec<AdvectionPiece>,
    /// Per x-row of storage cells, the largest c + |u_d| (m/s) per axis d over the row's
    /// interior cells, formed by the advection from the velocity it writes and the sound
    /// speed of step 2 (0 on rows that are not interior): the next stable time step then
    /// needs no pass over the cells (see `diagnostics::ice_time_step`).
    pub row_speed: Vec<[f64; 3]>,
    /// The change tick of the material's `CellFields` when `row_speed` was formed; the time
    /// step uses `row_speed` only if the cell fields have not been changed since.
    pub speed_tick: Option<bevy_ecs::change_detection::Tick>,
}

/// What one parallel piece of the advection keeps of the rows it has passed: room for
/// [`NQ`] quantities per cell, used as `[f64; Q]`.
#[derive(Clone, Debug, Default)]
pub struct AdvectionPiece {
    /// Per active axis, a ring of rows of limited gradients (increments per cell width),
    /// `grad[d]` holding axis d's of every cell of the rows in the ring (empty with
    /// `advection_order = 1`).
    pub grad: [Vec<f64>; 3],
    /// The storage row (flat index of its first cell) each ring slot holds; `usize::MAX`
    /// for none.
    pub grad_row: Vec<usize>,
    /// A ring of rows of the advected primitive quantities of every storage cell of a row
    /// (the first Q of [M, T, v, ½|u|², u_x, u_y, u_z]), packed when first needed so the
    /// stencils read one stream.
    pub prim: Vec<f64>,
    /// The storage row each slot of `prim` holds; `usize::MAX` for none.
    pub prim_row: Vec<usize>,
    /// The fluxes through the upper y faces of the last row passed (the lower faces of
    /// the next one); empty in 1D.
    pub flux_y: Vec<f64>,
    /// Per row of a z-plane, the fluxes through the upper z faces of that row in the last
    /// plane passed; empty below 3D.
    pub flux_z: Vec<f64>,
}

/// Viscous momentum source per cell (N), step 8; only with the `viscosity` effect.
#[derive(Component, Clone, Debug, Default)]
pub struct ViscousSource {
    /// Σ_faces θ μ ∇u·n A (the viscous force on the cell).
    pub force: Vec<DVec3>,
}

/// Constants of the ICE pipeline of a scene.
#[derive(Resource, Clone, Debug)]
pub struct IceConfig {
    /// Number of materials N (every material takes part in steps 2, 3, 5 and 10).
    pub n_mat: usize,
    /// EOS per material, in material order.
    pub eos: Vec<MaterialEos>,
    /// c_v per material.
    pub cv: Vec<f64>,
    /// Dynamic viscosity per material (Pa·s).
    pub viscosity: Vec<f64>,
    /// Momentum exchange K (N×N row-major, zero diagonal); empty without the effect.
    pub k_mom: Vec<f64>,
    /// Heat exchange H (N×N row-major, zero diagonal); empty without the effect.
    pub k_heat: Vec<f64>,
    /// Advection order (1 or 2).
    pub order: u8,
    /// Gravity (zero without the effect).
    pub gravity: DVec3,
    /// Reference pressure (Pa).
    pub p_ref: f64,
    /// Does the scene have solids (a coupled scene)?
    pub solids_present: bool,
    /// The `heat_source` effect's specific power on one fluid (step 8), if scheduled.
    pub heat_source: Option<mpmice_engine::scene::HeatSourceSpec>,
    /// Per material, when every material is an ideal gas: the constants of the closed-form
    /// equilibration (step 2). `None` if any material has another EOS.
    pub ideal_gas_constants: Option<Vec<IdealGasConstants>>,
    /// Coefficient C_q of the compressive artificial viscosity of the face pressures
    /// (0: none; see [`super::pressure::artificial_viscosity`]).
    pub artificial_viscosity: f64,
}

/// Constants of one ideal gas for the closed-form equilibration of step 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdealGasConstants {
    /// Gas constant R = (γ − 1) c_v (J/(kg·K)): p = ρ R T.
    pub r_gas: f64,
    /// γ: c² = γ R T.
    pub gamma: f64,
    /// 1/γ: κ = 1/(ρc²) = 1/(γ p).
    pub inv_gamma: f64,
}

/// Cell-wide ICE work arrays (all storage cells).
#[derive(Resource, Clone, Debug, Default)]
pub struct IceWork {
    /// Σ_m θ_m κ_m (1/Pa), step 2.
    pub sum_kappa: Vec<f64>,
    /// Σ_m ρ̄_m = Σ_m M_m/V (kg/m³), step 2.
    pub sum_rho: Vec<f64>,
    /// Per axis, the compressive artificial viscosity q_f (Pa) of each face (indexed by its
    /// upper-side cell, as the face velocities), step 5; added to step 6's face pressures.
    /// Empty without it.
    pub face_q: [Vec<f64>; 3],
    /// Step 5: the cells that took the root of the unlinearised volume condition, with
    /// their secant κ_m and Σθκ (`ice::pressure`); empty between steps, its capacity kept.
    pub expansion_secants: Vec<(usize, ([f64; MAX_MATERIALS], f64))>,
}

/// Raised by a fused pass (advection, pressure increment, equilibration) when a cell value
/// looks unhealthy; the health check then scans the state and names the first bad cell.
#[derive(Resource, Debug, Default)]
pub struct HealthFlag(std::sync::atomic::AtomicBool);

impl HealthFlag {
    /// Something looks wrong.
    #[inline]
    pub fn raise(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    /// Read and clear.
    pub fn take(&self) -> bool {
        self.0.swap(false, std::sync::atomic::Ordering::Relaxed)
    }
}

/// Cells whose step-5 pressure P_eq + ΔP fell to or below [`PRESSURE_FLOOR`] and was clamped
/// to it (the reference's silent `max(P, 1e-12)`): counted per step, reported in the
/// `invariants` of `summary.json`. A clamp means the volume-flux divergence asked for a
/// non-positive pressure; the run continues, but the count is a diagnosis.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PressureClamps {
    /// Clamped cells over all steps (cell-steps).
    pub cells: u64,
    /// Steps with at least one clamped cell.
    pub steps: u64,
    /// Most cells clamped in one step.
    pub max_per_step: u64,
    /// First step with a clamp.
    pub first_step: Option<u64>,
    /// The lowest-index cell clamped in the latest step with a clamp, and the pressure
    /// P_eq + ΔP step 5 asked for there (Pa).
    pub latest_cell: Option<(usize, f64)>,
    /// Cell-steps where the linear increment left no positive pressure and step 5 took the
    /// root of its unlinearised volume condition instead (`ice::pressure`), over all steps.
    pub expansion_roots: u64,
}

/// The floor of the step-5 pressure (Pa).
pub const PRESSURE_FLOOR: f64 = 1e-12;

/// The row structure of cell storage: loops run over x-rows (flat index = i + sx(j + sy k)).
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// Storage extent per axis.
    pub dims: [usize; 3],
    /// Interior cells per axis.
    pub n: [usize; 3],
    /// Ghost layers per axis (1 active, 0 inactive).
    pub g: [usize; 3],
    /// Flat stride per axis.
    pub stride: [usize; 3],
    /// Active axes.
    pub dim: usize,
    /// Cell size.
    pub dx: DVec3,
    /// Cell volume.
    pub vol: f64,
}

impl Layout {
    /// From the grid.
    pub fn new(grid: &Grid) -> Self {
        let dims = grid.cell_dims();
        Self {
            dims,
            n: grid.cells,
            g: [0, 1, 2].map(|d| grid.ghost(d)),
            stride: [0, 1, 2].map(|d| grid.cell_stride(d)),
            dim: grid.dim,
            dx: grid.dx,
            vol: grid.cell_volume(),
        }
    }

    /// Storage cells.
    #[inline]
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Never empty (a grid has at least one cell); for clippy.
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Row length (x extent).
    #[inline]
    pub fn row(&self) -> usize {
        self.dims[0]
    }

    /// Interior x range of a row.
    #[inline]
    pub fn interior_i(&self) -> std::ops::Range<usize> {
        self.g[0]..self.g[0] + self.n[0]
    }

    /// (j, k) of the row starting at flat index `start`.
    #[inline]
    pub fn row_jk(&self, start: usize) -> (usize, usize) {
        let r = start / self.dims[0];
        (r % self.dims[1], r / self.dims[1])
    }

    /// Is storage index `x` interior along axis `d`?
    #[inline]
    pub fn inside(&self, d: usize, x: usize) -> bool {
        x >= self.g[d] && x < self.g[d] + self.n[d]
    }

    /// Is the row (j, k) an interior row?
    #[inline]
    pub fn interior_row(&self, j: usize, k: usize) -> bool {
        self.inside(1, j) && self.inside(2, k)
    }

    /// The x range of faces (upper-side cell) along axis `d` in row (j, k), if the row has
    /// faces of axis `d`.
    #[inline]
    pub fn face_i(&self, d: usize, j: usize, k: usize) -> Option<std::ops::Range<usize>> {
        match d {
            0 => self.interior_row(j, k).then(|| 1..self.n[0] + 2),
            1 => (j >= 1 && j <= self.n[1] + 1 && self.inside(2, k)).then(|| self.interior_i()),
            _ => (k >= 1 && k <= self.n[2] + 1 && self.inside(1, j)).then(|| self.interior_i()),
        }
    }

    /// Rows of the piece `[offset, offset + len)` (whole rows): calls `f(row_start, j, k)`.
    #[inline(always)]
    pub fn rows(&self, offset: usize, len: usize, mut f: impl FnMut(usize, usize, usize)) {
        let sx = self.dims[0];
        let mut start = offset;
        while start < offset + len {
            let (j, k) = self.row_jk(start);
            f(start, j, k);
            start += sx;
        }
    }
}
