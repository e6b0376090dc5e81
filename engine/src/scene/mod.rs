//! Scene description: the TOML schema every scene (built-in or from a file) follows. SI units
//! throughout. The `--set key=value` override mechanism is in [`overrides`], the checks of
//! ranges and consistency in [`validate`](mod@validate).
//!
//! Conventions shared by all built-in scenes (so studies can drive any of them):
//! `resolution` (cells along `reference_length`), `end_time` (s), `shape_function`
//! (`linear` | `gimp`) and `advection_order` (1 | 2).

// Range checks are written `!(x > 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod overrides;
pub mod validate;

use crate::effects::{Effect, Effects};
use crate::error::{SceneError, SceneErrors};
use crate::grid::Grid;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The scene schema version written by `mpmice show`.
pub const FORMAT_VERSION: u32 = 1;

/// A complete scene.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Schema version (currently 1).
    #[serde(default = "format_version")]
    pub format_version: u32,
    /// Scene name (used in output and summaries).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Number of grid axes resolved: 1, 2 (plane strain / planar flow) or 3.
    pub dimension: usize,
    /// Cells along `reference_length`; sets the grid spacing.
    pub resolution: usize,
    /// Length (m) that `resolution` cells span.
    #[serde(default = "one")]
    pub reference_length: f64,
    /// End of the simulated time (s).
    pub end_time: f64,
    /// MPM shape functions.
    #[serde(default)]
    pub shape_function: ShapeFunction,
    /// ICE advection order: 1 (donor cell) or 2 (limited linear reconstruction).
    #[serde(default = "two_u8")]
    pub advection_order: u8,
    /// CFL-like factor applied to every physics' stable time step, in (0, 1).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// A fixed time step (s) instead of the CFL-based one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_dt: Option<f64>,
    /// If set, `fixed_dt` is the step at this resolution and scales as
    /// `fixed_dt · fixed_dt_resolution / resolution` (so `--set resolution=N` keeps the same
    /// Courant number).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_dt_resolution: Option<usize>,
    /// Upper bound on the time step (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_dt: Option<f64>,
    /// Let the fluid (acoustic) CFL also count the inactive axes of a 1D or 2D scene, with
    /// their slab thickness as the cell size: Δt ≤ CFL·Δx_d/(c + |u_d|) for all three axes d.
    /// This is the reference implementation's rule, whose 1D and 2D problems are 3D grids one
    /// cell thick; a scene set up to be compared with it step for step turns it on. Off by
    /// default (no wave crosses an unresolved axis).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub cfl_all_axes: bool,
    /// Check the invariants of validation.md §3.0 (finiteness, positivity, Σθ = 1, mass in a
    /// closed domain, no pressure clamp, no equilibration at its cap, no Δt collapse) after
    /// every step and stop at the first violation with a diagnosis. Every built-in
    /// `hard-case:` scene turns it on; it costs a pass over the state per step.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub watch_invariants: bool,
    /// Coefficient C_q ≥ 0 of the fluids' compressive artificial viscosity: each face where
    /// the two cells approach each other at Δu < 0 gets q_f = C_q ρ_f (Δu/2)² added to its
    /// face pressure (ICE step 6). C_q = (γ + 1)/2 gives the strong-shock pressure of two cold
    /// streams colliding at ±Δu/2, so a cold gas driven into a wall is stopped by the shock
    /// at once rather than piling up in the wall cell. 0 (the default): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub artificial_viscosity: f64,
    /// The physical effects simulated; only their systems are scheduled.
    pub effects: Vec<Effect>,
    /// Gravity (m/s²); used only with the `gravity` effect.
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Mass-proportional damping of the MPM grid acceleration (1/s); used only with the
    /// `artificial_damping` effect.
    #[serde(default)]
    pub damping: f64,
    /// Reference pressure (Pa): solid stresses are gauge stresses relative to it.
    #[serde(default = "p_atm")]
    pub reference_pressure: f64,
    /// Domain and its boundary conditions.
    pub domain: Domain,
    /// Materials, in exchange-coefficient order.
    pub materials: Vec<MaterialSpec>,
    /// Inter-material exchange coefficients.
    #[serde(default)]
    pub exchange: ExchangeSpec,
    /// Specific power added to one fluid (the `heat_source` effect).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_source: Option<HeatSourceSpec>,
    /// Output cadence.
    #[serde(default)]
    pub output: OutputSpec,
    /// External loads on solids (`[[loads]]`, see [`LoadSpec`]); used only with the
    /// `surface_pressure` effect.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub loads: Vec<LoadSpec>,
    /// Scene-specific analysis against an exact solution (interpreted by the scenario crate;
    /// its `type` key selects the analysis).
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub analysis: toml::Table,
    /// The block of the grid one rank of a distributed run builds (never in a scene file):
    /// [`Scene::grid`] is then that block's local grid, and the block's rank faces carry
    /// [`FaceBc::Neighbor`] (see [`Scene::on_block`]).
    #[serde(skip)]
    pub block: Option<crate::dist::Block>,
}

fn format_version() -> u32 {
    FORMAT_VERSION
}
fn one() -> f64 {
    1.0
}
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}
fn two_u8() -> u8 {
    2
}
fn two_usize() -> usize {
    2
}
fn default_cfl() -> f64 {
    0.4
}
fn p_atm() -> f64 {
    101_325.0
}
fn t_room() -> f64 {
    300.0
}
fn cv_default() -> f64 {
    716.0
}
fn unit() -> f64 {
    1.0
}
fn frames_default() -> usize {
    20
}
fn yes() -> bool {
    true
}

/// MPM shape (interpolation) functions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeFunction {
    /// Piecewise linear (tent): 2 nodes per axis.
    Linear,
    /// Uniform GIMP (uGIMP): 3 nodes per axis.
    #[default]
    Gimp,
}

/// Domain box and boundary conditions.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner (m). Inactive axes: the slab's lower bound.
    pub lower: [f64; 3],
    /// Upper corner (m). Inactive axes: lower + thickness (1 m if equal to lower).
    pub upper: [f64; 3],
    /// Boundary condition per face.
    #[serde(default)]
    pub boundaries: BoundarySpec,
}

/// Boundary condition per domain face. Faces of inactive axes are ignored.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// Face at x = lower.x.
    #[serde(default)]
    pub x_lower: FaceBc,
    /// Face at x = upper.x.
    #[serde(default)]
    pub x_upper: FaceBc,
    /// Face at y = lower.y.
    #[serde(default)]
    pub y_lower: FaceBc,
    /// Face at y = upper.y.
    #[serde(default)]
    pub y_upper: FaceBc,
    /// Face at z = lower.z.
    #[serde(default)]
    pub z_lower: FaceBc,
    /// Face at z = upper.z.
    #[serde(default)]
    pub z_upper: FaceBc,
}

impl Default for BoundarySpec {
    fn default() -> Self {
        Self {
            x_lower: FaceBc::Symmetry,
            x_upper: FaceBc::Symmetry,
            y_lower: FaceBc::Symmetry,
            y_upper: FaceBc::Symmetry,
            z_lower: FaceBc::Symmetry,
            z_upper: FaceBc::Symmetry,
        }
    }
}

impl BoundarySpec {
    /// As an array indexed by [`crate::grid::Face::slot`].
    pub fn as_array(&self) -> [FaceBc; 6] {
        [
            self.x_lower.clone(),
            self.x_upper.clone(),
            self.y_lower.clone(),
            self.y_upper.clone(),
            self.z_lower.clone(),
            self.z_upper.clone(),
        ]
    }
}

/// Boundary condition of one face.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaceBc {
    /// Reflective / free-slip: normal velocity zero, zero normal gradient of scalars.
    #[default]
    Symmetry,
    /// No-slip fixed wall: all velocity components zero, scalars zero-gradient.
    Wall,
    /// Zero normal gradient of everything (outflow, Neumann 0).
    ZeroGradient,
    /// Periodic (must be set on both faces of the axis).
    Periodic,
    /// Prescribed values in the ghost cells; unspecified variables are zero-gradient.
    Dirichlet {
        /// Pressure (Pa).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pressure: Option<f64>,
        /// Velocity (m/s).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocity: Option<[f64; 3]>,
        /// Temperature (K).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        temperature: Option<f64>,
        /// Micro-density (kg/m³).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        density: Option<f64>,
    },
    /// A rank face of a distributed run: the ghost cells hold the neighbour rank's cells,
    /// filled by exchange; no boundary condition touches them (never in a scene file).
    #[serde(skip)]
    Neighbor,
}

/// One material.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Name.
    pub name: String,
    /// Reference micro-density ρ₀ (kg/m³). For fluids, the density where a region gives
    /// neither density nor pressure.
    pub density: f64,
    /// Specific heat at constant volume c_v (J/(kg·K)).
    #[serde(default = "cv_default")]
    pub specific_heat: f64,
    /// Constitutive model: makes this a solid (MPM) material.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<LawSpec>,
    /// Equation of state: makes this a fluid (ICE) material.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eos: Option<LawSpec>,
    /// Dynamic viscosity μ (Pa·s) of a fluid; used with the `viscosity` effect.
    #[serde(default)]
    pub viscosity: f64,
    /// Particles per cell along each active axis (solids).
    #[serde(default = "two_usize")]
    pub particles_per_cell: usize,
    /// How a solid's particles fill a lattice sub-cell that a region boundary cuts
    /// (`fill = "centre"` or `"clipped"`; solids only).
    #[serde(default, skip_serializing_if = "Fill::is_centre")]
    pub fill: Fill,
    /// Regions the material initially occupies, with their initial state.
    pub regions: Vec<Region>,
}

/// How a solid's particle lattice represents a region boundary that cuts a sub-cell (the
/// box of side Δx/`particles_per_cell` around a lattice point, one particle each).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Fill {
    /// The reference implementation's rule: a particle where the sub-cell's centre is inside a
    /// region, with the whole sub-cell's volume. The body is a staircase of sub-cells; its
    /// volume is exact only for boundaries on the lattice.
    #[default]
    Centre,
    /// A particle wherever a region overlaps the sub-cell, with the volume (and mass) of the
    /// overlap, at the overlap's centroid: the body's volume, mass and first moment are the
    /// region's, to the sampling error of the overlap. Sub-cells no boundary cuts are
    /// seeded exactly as by `centre`. Meant for uGIMP: with linear shape functions the
    /// thinnest particles of a pressure-loaded boundary drift (measured on `cylinder`,
    /// where uGIMP with this fill has 0.68× the stress error of `centre`: docs/README.md).
    Clipped,
}

impl Fill {
    /// The default (`centre`).
    pub fn is_centre(&self) -> bool {
        *self == Fill::Centre
    }
}

/// A material law, selected by name: a solid's constitutive model (`model`) or a fluid's
/// equation of state (`eos`). The engine knows no laws and checks no parameters: `type`
/// names a law registered with `mpmice_systems::models::ModelRegistry` (the built-in ones or
/// one added at run time), the other keys are its parameters, and the law checks them itself
/// (each model and EOS validates its own table where it is defined). In TOML:
/// `model = { type = "linear_elastic", youngs_modulus = 1e6, poisson_ratio = 0.3 }`.
///
/// `type = "custom"` is the second spelling, for a law registered at run time: `name` selects
/// it and `params` holds its parameters
/// (`model = { type = "custom", name = "kelvin_voigt", params = { ... } }`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct LawSpec {
    /// The `type` key: a registered law's name, or `custom`.
    pub law: String,
    /// The other keys.
    pub params: toml::Table,
}

/// The `type` that selects a law by its `name` key, with its parameters under `params`.
pub const CUSTOM_LAW: &str = "custom";

/// The law a [`LawSpec`] selects, resolved from either spelling.
#[derive(Clone, Debug, PartialEq)]
pub struct SelectedLaw {
    /// The registered name.
    pub name: String,
    /// The law's parameter table.
    pub params: toml::Table,
    /// Where the parameters sit inside the spec: `""`, or `"params."` for `type = "custom"`
    /// (prefix of a parameter's field path).
    pub params_path: &'static str,
}

impl LawSpec {
    /// The law `law` with parameter table `params`.
    pub fn new(law: impl Into<String>, params: toml::Table) -> Self {
        Self {
            law: law.into(),
            params,
        }
    }

    /// The law `law` with the parameters of `params` (a struct serializing to a table).
    pub fn with_params<T: Serialize>(law: impl Into<String>, params: &T) -> Self {
        Self::new(
            law,
            toml::Table::try_from(params).expect("law parameters serialize to a table"),
        )
    }

    /// The registered name and the parameters this spec selects. The error names the key
    /// (relative to the spec) and what is wrong.
    pub fn selected(&self) -> Result<SelectedLaw, SceneError> {
        if self.law != CUSTOM_LAW {
            return Ok(SelectedLaw {
                name: self.law.clone(),
                params: self.params.clone(),
                params_path: "",
            });
        }
        if let Some(key) = self.params.keys().find(|k| *k != "name" && *k != "params") {
            return Err(SceneError::new(
                key.as_str(),
                format!("unknown field `{key}`, expected `name` or `params`"),
            ));
        }
        let name = match self.params.get("name") {
            Some(toml::Value::String(n)) => n.clone(),
            Some(_) => return Err(SceneError::new("name", "must be a string")),
            None => {
                return Err(SceneError::new(
                    "name",
                    "missing field `name` (the registered law's name)",
                ));
            }
        };
        let params = match self.params.get("params") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(SceneError::new("params", "must be a table")),
            None => toml::Table::new(),
        };
        Ok(SelectedLaw {
            name,
            params,
            params_path: "params.",
        })
    }
}

impl TryFrom<toml::Table> for LawSpec {
    type Error = String;

    fn try_from(mut params: toml::Table) -> Result<Self, String> {
        match params.remove("type") {
            Some(toml::Value::String(law)) => Ok(Self { law, params }),
            Some(other) => Err(format!(
                "`type` must be a string naming the law, got {other}"
            )),
            None => Err("missing field `type` (the law's name)".to_string()),
        }
    }
}

impl Serialize for LawSpec {
    /// As one table, `type` first.
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(1 + self.params.len()))?;
        map.serialize_entry("type", &self.law)?;
        for (key, value) in &self.params {
            map.serialize_entry(key, value)?;
        }
        map.end()
    }
}

/// A region of initial material.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Geometry.
    pub shape: Shape,
    /// Uniform initial velocity (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// A spatially varying initial velocity, added to `velocity`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_profile: Option<VelocityProfile>,
    /// Temperature (K).
    #[serde(default = "t_room")]
    pub temperature: f64,
    /// Fluid pressure (Pa); with `temperature` it sets the density through the EOS.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure: Option<f64>,
    /// Fluid micro-density (kg/m³); with `pressure` it sets the temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// Volume fraction in the region, in [0, 1]: a fluid's share of the cell; for a solid
    /// (in (0, 1]) the share of its particle lattice it fills (below 1: a dilute solid mixed
    /// with the fluids of every cell).
    #[serde(default = "unit")]
    pub volume_fraction: f64,
    /// A smooth variation added to `volume_fraction` (fluids), e.g. a bump to advect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume_fraction_profile: Option<ScalarProfile>,
}

/// A smooth scalar field added to a region's uniform value.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ScalarProfile {
    /// amplitude · exp(−|x − center|²/width²) over the active axes.
    Gaussian {
        /// Peak value.
        amplitude: f64,
        /// Centre (m).
        center: [f64; 3],
        /// e-folding half-width (m), > 0.
        width: f64,
    },
    /// amplitude · sin(wavenumber · (x − origin)).
    SineX {
        /// Amplitude.
        amplitude: f64,
        /// Wavenumber (1/m).
        wavenumber: f64,
        /// Origin of the phase (m).
        #[serde(default)]
        origin: f64,
    },
}

impl ScalarProfile {
    /// Value at point `p` (only the first `dim` axes count).
    pub fn at(&self, p: DVec3, dim: usize) -> f64 {
        match self {
            ScalarProfile::Gaussian {
                amplitude,
                center,
                width,
            } => {
                let r2: f64 = (0..dim).map(|d| (p[d] - center[d]).powi(2)).sum();
                amplitude * (-r2 / (width * width)).exp()
            }
            ScalarProfile::SineX {
                amplitude,
                wavenumber,
                origin,
            } => amplitude * (wavenumber * (p.x - origin)).sin(),
        }
    }
}

/// Region geometry. In 2D, spheres are disks (distance in x–y); in 1D, intervals.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Axis-aligned box.
    Box {
        /// Lower corner (m).
        lower: [f64; 3],
        /// Upper corner (m).
        upper: [f64; 3],
    },
    /// Sphere (disk in 2D).
    Sphere {
        /// Centre (m).
        center: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
    },
    /// Spherical (cylindrical in 2D) shell r_i ≤ r ≤ r_o.
    Annulus {
        /// Centre (m).
        center: [f64; 3],
        /// Inner radius (m), ≥ 0.
        inner_radius: f64,
        /// Outer radius (m), > inner.
        outer_radius: f64,
    },
    /// The whole domain.
    Everywhere,
}

impl Shape {
    /// Is the point inside, considering only the first `dim` axes?
    pub fn contains(&self, p: DVec3, dim: usize) -> bool {
        let r =
            |c: &[f64; 3]| -> f64 { (0..dim).map(|d| (p[d] - c[d]).powi(2)).sum::<f64>().sqrt() };
        match self {
            Shape::Box { lower, upper } => (0..dim).all(|d| p[d] >= lower[d] && p[d] < upper[d]),
            Shape::Sphere { center, radius } => r(center) < *radius,
            Shape::Annulus {
                center,
                inner_radius,
                outer_radius,
            } => {
                let rr = r(center);
                rr >= *inner_radius && rr < *outer_radius
            }
            Shape::Everywhere => true,
        }
    }
}

/// A spatially varying initial velocity.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum VelocityProfile {
    /// v_x = amplitude · sin(wavenumber · (x − origin)).
    SineX {
        /// Amplitude (m/s).
        amplitude: f64,
        /// Wavenumber (1/m).
        wavenumber: f64,
        /// Origin of the phase (m).
        #[serde(default)]
        origin: f64,
    },
}

impl VelocityProfile {
    /// Velocity at point p.
    pub fn at(&self, p: DVec3) -> DVec3 {
        match self {
            VelocityProfile::SineX {
                amplitude,
                wavenumber,
                origin,
            } => DVec3::new(amplitude * (wavenumber * (p.x - origin)).sin(), 0.0, 0.0),
        }
    }
}

/// Exchange coefficients, as upper-triangle lists in the order (0,1), (0,2), …, (1,2), …
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExchangeSpec {
    /// Momentum exchange K_rs (kg/(m³·s)), 0 ≤ K ≤ 1e20.
    #[serde(default)]
    pub momentum: Vec<f64>,
    /// Heat exchange H_rs (W/(m³·K)), 0 ≤ H ≤ 1e20.
    #[serde(default)]
    pub heat: Vec<f64>,
}

/// A specified specific power q (W/kg) put into the internal energy of one fluid material in
/// every cell where its volume fraction exceeds `min_volume_fraction`, for t in [start, end)
/// (step 8: E_L += q Δt M). The reference implementation's "add heat" source, which the
/// pressurized cylinder uses to raise the pressure of its inner gas.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HeatSourceSpec {
    /// Index of the heated fluid material.
    pub material: usize,
    /// Specific power q (W/kg), ≥ 0.
    pub power: f64,
    /// Start time (s), ≥ 0.
    #[serde(default)]
    pub start: f64,
    /// End time (s), > start.
    pub end: f64,
    /// Cells with the material's θ above this are heated (default 1e-3, as the reference).
    #[serde(default = "heat_source_min_theta")]
    pub min_volume_fraction: f64,
}

fn heat_source_min_theta() -> f64 {
    1e-3
}

/// Output cadence.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Number of output frames over the run (plus the initial one); 0 writes only the final.
    #[serde(default = "frames_default")]
    pub frames: usize,
    /// Write VTK files.
    #[serde(default = "yes")]
    pub vtk: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            frames: frames_default(),
            vtk: true,
        }
    }
}

impl Scene {
    /// A scene with the schema's defaults (what a scene file that omits those keys gets),
    /// no materials and no analysis; constructors of built-in scenes start from it.
    pub fn new(
        name: &str,
        description: &str,
        dimension: usize,
        resolution: usize,
        end_time: f64,
        domain: Domain,
        effects: Vec<Effect>,
    ) -> Scene {
        Scene {
            format_version: FORMAT_VERSION,
            name: name.into(),
            description: description.into(),
            dimension,
            resolution,
            reference_length: one(),
            end_time,
            shape_function: ShapeFunction::default(),
            advection_order: two_u8(),
            cfl: default_cfl(),
            fixed_dt: None,
            fixed_dt_resolution: None,
            max_dt: None,
            cfl_all_axes: false,
            watch_invariants: false,
            artificial_viscosity: 0.0,
            effects,
            gravity: [0.0; 3],
            damping: 0.0,
            reference_pressure: p_atm(),
            domain,
            materials: Vec::new(),
            exchange: ExchangeSpec::default(),
            heat_source: None,
            output: OutputSpec::default(),
            loads: Vec::new(),
            analysis: toml::Table::new(),
            block: None,
        }
    }

    /// Parse from TOML text.
    pub fn from_toml(text: &str) -> Result<Scene, SceneErrors> {
        let value: toml::Table = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|span| {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.rfind('\n').map_or(before, |i| &before[i + 1..]);
                format!("line {line}, column {}: ", column.chars().count() + 1)
            });
            SceneErrors(vec![SceneError::new(
                "scene file",
                format!("{}{}", at.unwrap_or_default(), e.message()),
            )])
        })?;
        Scene::from_table(value)
    }

    /// Deserialize from a TOML table (after overrides).
    pub fn from_table(table: toml::Table) -> Result<Scene, SceneErrors> {
        let text = toml::to_string(&table)
            .map_err(|e| SceneErrors(vec![SceneError::new("scene", e.to_string())]))?;
        toml::from_str::<Scene>(&text).map_err(|e| {
            let field = e
                .span()
                .and_then(|s| text.get(..s.start))
                .map(|before| locate_field(&text, before.len()))
                .unwrap_or_else(|| "scene".to_string());
            SceneErrors(vec![SceneError::new(field, e.message().to_string())])
        })
    }

    /// Serialize as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("scene serializes")
    }

    /// As a TOML table (for overrides).
    pub fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("scene converts")
    }

    /// The fixed time step at the scene's resolution, if any.
    pub fn effective_fixed_dt(&self) -> Option<f64> {
        let dt = self.fixed_dt?;
        Some(match self.fixed_dt_resolution {
            Some(r) if r > 0 => dt * r as f64 / self.resolution as f64,
            _ => dt,
        })
    }

    /// The effects as a set.
    pub fn effect_set(&self) -> Effects {
        Effects::from_list(&self.effects)
    }

    /// The grid implied by domain, dimension and resolution.
    pub fn grid(&self) -> Grid {
        let whole = self.whole_grid();
        match &self.block {
            None => whole,
            Some(b) => Grid::block_of(&whole, b),
        }
    }

    /// The grid of the whole domain (for one rank of a distributed run too).
    pub fn whole_grid(&self) -> Grid {
        let mut cells = [1usize; 3];
        let mut dx = DVec3::ONE;
        let lower = DVec3::from_array(self.domain.lower);
        for d in 0..3 {
            let extent = self.domain.upper[d] - self.domain.lower[d];
            if d < self.dimension {
                let n = ((extent / self.reference_length) * self.resolution as f64)
                    .round()
                    .max(1.0) as usize;
                cells[d] = n;
                dx[d] = extent / n as f64;
            } else {
                dx[d] = if extent > 0.0 { extent } else { 1.0 };
            }
        }
        Grid::new(self.dimension, lower, dx, cells)
    }

    /// This scene as one rank of a distributed run builds it: its grid is `block` of the
    /// whole grid, and the block's rank faces are [`FaceBc::Neighbor`].
    pub fn on_block(&self, block: crate::dist::Block) -> Scene {
        let mut s = self.clone();
        let b = &mut s.domain.boundaries;
        let faces = [
            &mut b.x_lower,
            &mut b.x_upper,
            &mut b.y_lower,
            &mut b.y_upper,
            &mut b.z_lower,
            &mut b.z_upper,
        ];
        for (f, rank_face) in faces.into_iter().zip(block.rank_face) {
            if rank_face {
                *f = FaceBc::Neighbor;
            }
        }
        s.block = Some(block);
        s
    }
}

/// Best-effort dotted path of the key at byte `offset` of `text` (the TOML we serialized),
/// with every array-of-tables element indexed: `materials[0].regions[1].velocity`.
fn locate_field(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    // elements seen so far of each array of tables (nested counts restart with their parent)
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let enter_element = |name: &str, counts: &mut std::collections::BTreeMap<String, usize>| {
        *counts.entry(name.to_string()).or_insert(0) += 1;
        let nested = format!("{name}.");
        counts.retain(|k, _| !k.starts_with(&nested));
    };
    // `a.b.c` with each component that is an array of tables followed by its current index
    let indexed = |name: &str, counts: &std::collections::BTreeMap<String, usize>| -> String {
        let mut path = String::new();
        let mut prefix = String::new();
        for part in name.split('.') {
            if !prefix.is_empty() {
                prefix.push('.');
                path.push('.');
            }
            prefix.push_str(part);
            path.push_str(part);
            if let Some(k) = counts.get(&prefix) {
                path.push_str(&format!("[{}]", k - 1));
            }
        }
        path
    };
    let mut table = String::new();
    for line in before.lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.strip_suffix("]]")) {
            enter_element(name, &mut counts);
            table = indexed(name, &counts);
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            table = indexed(name, &counts);
        }
    }
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("").trim();
    if line.starts_with('[') {
        // The error is about a whole table: name it by its header.
        let name = line.trim_start_matches('[').trim_end_matches(']');
        if line.starts_with("[[") {
            enter_element(name, &mut counts);
        }
        return indexed(name, &counts);
    }
    let key = line
        .split('=')
        .next()
        .map(|k| k.trim().to_string())
        .unwrap_or_default();
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

// ---------------------------------------------------------------------------------------
// Surface loads on solids (`[[loads]]`, effect `surface_pressure`): the types and the ramp
// (their validation is in `validate.rs`); the system that applies them is
// `mpmice_systems::mpm::surface_pressure`.
// ---------------------------------------------------------------------------------------

/// An external load on a solid material.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadSpec {
    /// A gauge pressure P(t) filling the disk |x − center| < radius (2D only) and pushing on
    /// the solid around it: the body's surface at r = radius (the material lies at r ≥ radius,
    /// e.g. the bore of a cylinder). The surface is the part of that circle inside the domain.
    Pressure {
        /// Index of the loaded solid in `materials`.
        material: usize,
        /// Centre of the circle (m).
        center: [f64; 3],
        /// Radius of the loaded surface (m), > 0.
        radius: f64,
        /// Full gauge pressure P (Pa), finite.
        pressure: f64,
        /// Time over which the pressure rises from 0 to P (s), ≥ 0 (0: applied at once).
        ramp_time: f64,
        /// Shape of the rise.
        #[serde(default)]
        ramp: RampShape,
    },
}

/// How a load rises from 0 to its full value over `ramp_time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RampShape {
    /// P(t) = P·½(1 − cos(π t/t_ramp)) for t < t_ramp: zero rate at both ends, so the rise
    /// starts and stops without a kink that would ring the body.
    #[default]
    Cosine,
    /// P(t) = P·t/t_ramp for t < t_ramp.
    Linear,
}

impl RampShape {
    /// Fraction of the full load at time `t` for a ramp of `ramp_time` (1 from `ramp_time` on).
    pub fn fraction(self, t: f64, ramp_time: f64) -> f64 {
        if !(t < ramp_time) {
            return 1.0;
        }
        let s = (t / ramp_time).max(0.0);
        match self {
            RampShape::Cosine => 0.5 * (1.0 - (std::f64::consts::PI * s).cos()),
            RampShape::Linear => s,
        }
    }
}
