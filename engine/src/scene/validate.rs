//! Validation of a scene: ranges and consistency of the schema's fields, every problem
//! reported at once, each naming the field and the allowed range.
//!
//! The parameters of a material's `model` and `eos` are not checked here: the engine knows no
//! laws. The law a [`LawSpec`](super::LawSpec) selects checks its own table
//! (`mpmice_systems::models::ModelRegistry::validate` runs [`Scene::validate`] and those
//! checks).

// Range checks are written `!(x > 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{FORMAT_VERSION, FaceBc, LoadSpec, Scene, Shape};
use crate::effects::Effect;
use crate::error::{SceneError, SceneErrors};

impl Scene {
    /// The largest CFL number a 2D or 3D scene with fluids accepts (none in 1D or without
    /// fluids). The ICE step takes Δt = CFL·min_d Δx_d/(c + |u_d|), the fastest axis alone,
    /// but its explicit pressure update (step 5) couples the axes: a gas at rest with a 10 %
    /// pressure bump stays sane at CFL 0.55 in 2D and 0.45 in 3D and reaches the pressure
    /// floor within 15 steps at 0.6 (2D) and 0.5 (3D); in 1D it runs at 0.99. A steel disk at
    /// rest in air stops at 0.65 (2D). The limits keep a margin below those.
    pub fn fluid_cfl_limit(&self) -> Option<f64> {
        if !self.effects.contains(&Effect::FluidFlow) {
            return None;
        }
        match self.dimension {
            2 => Some(0.5),
            3 => Some(0.4),
            _ => None,
        }
    }

    /// Check ranges and consistency; report every problem at once.
    pub fn validate(&self) -> Result<(), SceneErrors> {
        let mut errs = Vec::new();
        let mut bad = |f: String, m: String| errs.push(SceneError::new(f, m));
        if self.format_version != FORMAT_VERSION {
            bad(
                "format_version".into(),
                format!("must be {FORMAT_VERSION}, got {}", self.format_version),
            );
        }
        if !(1..=3).contains(&self.dimension) {
            bad(
                "dimension".into(),
                format!("must be 1, 2 or 3, got {}", self.dimension),
            );
        }
        if self.resolution == 0 || self.resolution > 100_000 {
            bad(
                "resolution".into(),
                format!("must be in [1, 100000], got {}", self.resolution),
            );
        }
        if !(self.reference_length > 0.0 && self.reference_length.is_finite()) {
            bad(
                "reference_length".into(),
                format!("must be > 0 m, got {}", self.reference_length),
            );
        }
        if !(self.end_time > 0.0 && self.end_time.is_finite()) {
            bad(
                "end_time".into(),
                format!("must be > 0 s, got {}", self.end_time),
            );
        }
        if !(self.cfl > 0.0 && self.cfl < 1.0) {
            bad("cfl".into(), format!("must be in (0, 1), got {}", self.cfl));
        } else if let Some(max) = self.fluid_cfl_limit()
            && self.cfl > max
        {
            bad(
                "cfl".into(),
                format!(
                    "must be in (0, {max}] in a {}D scene with fluids (the time step takes the \
                     fastest axis, and the explicit pressure step went unstable at 0.6 in 2D and \
                     0.5 in 3D), got {}",
                    self.dimension, self.cfl
                ),
            );
        }
        if !(self.artificial_viscosity >= 0.0 && self.artificial_viscosity.is_finite()) {
            bad(
                "artificial_viscosity".into(),
                format!(
                    "must be a finite C_q ≥ 0, got {}",
                    self.artificial_viscosity
                ),
            );
        }
        if !(1..=2).contains(&self.advection_order) {
            bad(
                "advection_order".into(),
                format!("must be 1 or 2, got {}", self.advection_order),
            );
        }
        if let Some(dt) = self.fixed_dt
            && !(dt > 0.0 && dt.is_finite())
        {
            bad("fixed_dt".into(), format!("must be > 0 s, got {dt}"));
        }
        if self.fixed_dt_resolution == Some(0) {
            bad("fixed_dt_resolution".into(), "must be ≥ 1".into());
        }
        if let Some(dt) = self.max_dt
            && !(dt > 0.0)
        {
            bad("max_dt".into(), format!("must be > 0 s, got {dt}"));
        }
        if self.damping < 0.0 || !self.damping.is_finite() {
            bad(
                "damping".into(),
                format!("must be ≥ 0 1/s, got {}", self.damping),
            );
        }
        if !(self.reference_pressure > 0.0) {
            bad(
                "reference_pressure".into(),
                format!("must be > 0 Pa, got {}", self.reference_pressure),
            );
        }
        finite3(&mut bad, "gravity", &self.gravity, "m/s²");
        finite3(&mut bad, "domain.lower", &self.domain.lower, "m");
        finite3(&mut bad, "domain.upper", &self.domain.upper, "m");
        for d in 0..self.dimension.min(3) {
            if !(self.domain.upper[d] > self.domain.lower[d]) {
                bad(
                    format!("domain.upper[{d}]"),
                    format!(
                        "must be > domain.lower[{d}] = {}, got {}",
                        self.domain.lower[d], self.domain.upper[d]
                    ),
                );
            }
        }
        // A D-dimensional scene has no motion along its inactive axes (MPM sums only the
        // active lanes), so gravity along one of them would be silently dropped.
        if self.effects.contains(&Effect::Gravity) && (1..=3).contains(&self.dimension) {
            for d in self.dimension..3 {
                if self.gravity[d] != 0.0 {
                    let axis = ["x", "y", "z"][d];
                    bad(
                        format!("gravity[{d}]"),
                        format!(
                            "must be 0 on the inactive {axis} axis of a {}D scene, got {} m/s²",
                            self.dimension, self.gravity[d]
                        ),
                    );
                }
            }
        }
        let faces = self.domain.boundaries.as_array();
        for d in 0..self.dimension.min(3) {
            let (lo, hi) = (&faces[2 * d], &faces[2 * d + 1]);
            if (*lo == FaceBc::Periodic) != (*hi == FaceBc::Periodic) {
                let axis = ["x", "y", "z"][d];
                bad(
                    format!("domain.boundaries.{axis}_lower"),
                    format!("periodic must be set on both {axis}_lower and {axis}_upper"),
                );
            }
        }
        if self.materials.is_empty() {
            bad(
                "materials".into(),
                "at least one material is required".into(),
            );
        }
        let has = |e: Effect| self.effects.contains(&e);
        // A parameter whose effect is off is never read: gravity = [0, −9.81, 0] without the
        // `gravity` effect ran `ok` with a steel disk that never fell.
        let ignored = |set: bool, e: Effect| set && !has(e);
        let unused = |e: Effect| {
            format!(
                "is set but the `{}` effect is off, so it would be ignored: add \"{}\" to `effects` or set it to 0",
                e.name(),
                e.name()
            )
        };
        if ignored(self.gravity.iter().any(|&g| g != 0.0), Effect::Gravity) {
            bad("gravity".into(), unused(Effect::Gravity));
        }
        if ignored(self.damping != 0.0, Effect::ArtificialDamping) {
            bad("damping".into(), unused(Effect::ArtificialDamping));
        }
        for (key, list, e) in [
            (
                "momentum",
                &self.exchange.momentum,
                Effect::MomentumExchange,
            ),
            ("heat", &self.exchange.heat, Effect::HeatExchange),
        ] {
            if ignored(list.iter().any(|&k| k != 0.0), e) {
                bad(format!("exchange.{key}"), unused(e));
            }
        }
        for (i, m) in self.materials.iter().enumerate() {
            let f = |k: &str| format!("materials[{i}].{k}");
            if !(m.density > 0.0 && m.density.is_finite()) {
                bad(
                    f("density"),
                    format!("must be > 0 kg/m³, got {}", m.density),
                );
            }
            if !(m.specific_heat > 0.0) {
                bad(
                    f("specific_heat"),
                    format!("must be > 0 J/(kg·K), got {}", m.specific_heat),
                );
            }
            if !(m.viscosity >= 0.0 && m.viscosity.is_finite()) {
                bad(
                    f("viscosity"),
                    format!("must be ≥ 0 Pa·s, got {}", m.viscosity),
                );
            }
            match (&m.model, &m.eos) {
                (None, None) => bad(
                    f("model"),
                    "a material needs either `model` (solid) or `eos` (fluid)".into(),
                ),
                (Some(_), Some(_)) => bad(
                    f("eos"),
                    "a material has either `model` (solid) or `eos` (fluid), not both".into(),
                ),
                _ => {}
            }
            if m.model.is_some() {
                if !has(Effect::SolidMechanics) {
                    bad(
                        "effects".into(),
                        format!("material `{}` is a solid: add \"solid_mechanics\"", m.name),
                    );
                }
                if !(1..=8).contains(&m.particles_per_cell) {
                    bad(
                        f("particles_per_cell"),
                        format!("must be in [1, 8], got {}", m.particles_per_cell),
                    );
                }
            }
            if m.model.is_none() && !m.fill.is_centre() {
                bad(
                    f("fill"),
                    "only a solid's particles have a fill rule; a fluid's θ follows the solids"
                        .into(),
                );
            }
            if m.eos.is_some() && !has(Effect::FluidFlow) {
                bad(
                    "effects".into(),
                    format!("material `{}` is a fluid: add \"fluid_flow\"", m.name),
                );
            }
            if m.regions.is_empty() {
                bad(f("regions"), "at least one region is required".into());
            }
            for (j, r) in m.regions.iter().enumerate() {
                let g = |k: &str| format!("materials[{i}].regions[{j}].{k}");
                finite3(&mut bad, &g("velocity"), &r.velocity, "m/s");
                match &r.shape {
                    Shape::Box { lower, upper } => {
                        finite3(&mut bad, &g("shape.lower"), lower, "m");
                        finite3(&mut bad, &g("shape.upper"), upper, "m");
                    }
                    Shape::Sphere { center, .. } | Shape::Annulus { center, .. } => {
                        finite3(&mut bad, &g("shape.center"), center, "m")
                    }
                    Shape::Everywhere => {}
                }
                if !(r.temperature > 0.0 && r.temperature.is_finite()) {
                    bad(
                        g("temperature"),
                        format!("must be > 0 K, got {}", r.temperature),
                    );
                }
                if let Some(p) = r.pressure
                    && !(p > 0.0)
                {
                    bad(g("pressure"), format!("must be > 0 Pa, got {p}"));
                }
                if let Some(rho) = r.density
                    && !(rho > 0.0)
                {
                    bad(g("density"), format!("must be > 0 kg/m³, got {rho}"));
                }
                if !(0.0..=1.0).contains(&r.volume_fraction) {
                    bad(
                        g("volume_fraction"),
                        format!("must be in [0, 1], got {}", r.volume_fraction),
                    );
                }
                match &r.shape {
                    Shape::Sphere { radius, .. } if !(*radius > 0.0 && radius.is_finite()) => {
                        bad(g("shape.radius"), format!("must be > 0 m, got {radius}"))
                    }
                    Shape::Annulus {
                        inner_radius,
                        outer_radius,
                        ..
                    } if !(*inner_radius >= 0.0
                        && outer_radius > inner_radius
                        && outer_radius.is_finite()) =>
                    {
                        bad(
                            g("shape.outer_radius"),
                            "need 0 ≤ inner_radius < outer_radius, finite".into(),
                        )
                    }
                    Shape::Box { lower, upper }
                        if (0..self.dimension.min(3)).any(|d| upper[d] <= lower[d]) =>
                    {
                        bad(
                            g("shape.upper"),
                            "must exceed shape.lower on every active axis".into(),
                        )
                    }
                    _ => {}
                }
            }
        }
        let n = self.materials.len();
        let pairs = n * n.saturating_sub(1) / 2;
        for (key, list) in [
            ("momentum", &self.exchange.momentum),
            ("heat", &self.exchange.heat),
        ] {
            if !list.is_empty() && list.len() != pairs {
                bad(
                    format!("exchange.{key}"),
                    format!(
                        "needs N(N−1)/2 = {pairs} entries for {n} materials, got {}",
                        list.len()
                    ),
                );
            }
            for (k, v) in list.iter().enumerate() {
                if !(*v >= 0.0 && *v <= 1e20) {
                    bad(
                        format!("exchange.{key}[{k}]"),
                        format!("must be in [0, 1e20], got {v}"),
                    );
                }
            }
        }
        match (&self.heat_source, has(Effect::HeatSource)) {
            (None, true) => bad(
                "heat_source".into(),
                "the heat_source effect needs a [heat_source] table (material, power, end)".into(),
            ),
            (Some(h), _) => {
                match self.materials.get(h.material) {
                    None => bad(
                        "heat_source.material".into(),
                        format!("must be a material index in [0, {}), got {}", n, h.material),
                    ),
                    Some(m) if m.eos.is_none() => bad(
                        "heat_source.material".into(),
                        format!(
                            "material {} (`{}`) is not a fluid; only fluids are heated",
                            h.material, m.name
                        ),
                    ),
                    _ => {}
                }
                if !(h.power >= 0.0 && h.power.is_finite()) {
                    bad(
                        "heat_source.power".into(),
                        format!("must be a finite specific power ≥ 0 W/kg, got {}", h.power),
                    );
                }
                if !(h.start >= 0.0 && h.start.is_finite()) {
                    bad(
                        "heat_source.start".into(),
                        format!("must be a finite time ≥ 0 s, got {}", h.start),
                    );
                }
                if !(h.end > h.start && h.end.is_finite()) {
                    bad(
                        "heat_source.end".into(),
                        format!("must be finite and > start = {} s, got {}", h.start, h.end),
                    );
                }
                if !(h.min_volume_fraction >= 0.0 && h.min_volume_fraction < 1.0) {
                    bad(
                        "heat_source.min_volume_fraction".into(),
                        format!("must be in [0, 1), got {}", h.min_volume_fraction),
                    );
                }
            }
            (None, false) => {}
        }
        if has(Effect::MomentumExchange) && n > 1 && self.exchange.momentum.len() != pairs {
            bad(
                "exchange.momentum".into(),
                "the momentum_exchange effect needs coefficients".into(),
            );
        }
        if has(Effect::HeatExchange) && n > 1 && self.exchange.heat.len() != pairs {
            bad(
                "exchange.heat".into(),
                "the heat_exchange effect needs coefficients".into(),
            );
        }
        errs.extend(self.validate_loads());
        if errs.is_empty()
            && let Some(e) = self.memory_check(machine_memory_bytes())
        {
            errs.push(e);
        }
        if errs.is_empty() {
            Ok(())
        } else {
            Err(SceneErrors(errs))
        }
    }
}

impl Scene {
    /// Range and consistency checks of `loads` (called by [`Scene::validate`]).
    fn validate_loads(&self) -> Vec<SceneError> {
        let mut errs = Vec::new();
        let declared = self.effects.contains(&Effect::SurfacePressure);
        if declared && self.loads.is_empty() {
            errs.push(SceneError::new(
                "loads",
                "the surface_pressure effect needs at least one [[loads]] entry",
            ));
        }
        if !declared && !self.loads.is_empty() {
            errs.push(SceneError::new(
                "effects",
                "the scene has [[loads]]: add \"surface_pressure\"",
            ));
        }
        for (k, load) in self.loads.iter().enumerate() {
            let f = |key: &str| format!("loads[{k}].{key}");
            let LoadSpec::Pressure {
                material,
                center,
                radius,
                pressure,
                ramp_time,
                ..
            } = load;
            if self.dimension != 2 {
                errs.push(SceneError::new(
                    f("type"),
                    format!(
                        "a pressure load is implemented for 2D (plane strain) scenes only, got dimension {}",
                        self.dimension
                    ),
                ));
            }
            match self.materials.get(*material) {
                None => errs.push(SceneError::new(
                    f("material"),
                    format!(
                        "must be a material index in [0, {}), got {material}",
                        self.materials.len()
                    ),
                )),
                Some(m) if m.model.is_none() => errs.push(SceneError::new(
                    f("material"),
                    format!("material {material} (`{}`) is not a solid", m.name),
                )),
                _ => {}
            }
            if !center.iter().all(|c| c.is_finite()) {
                errs.push(SceneError::new(
                    f("center"),
                    format!("must be finite, got {center:?}"),
                ));
            }
            if !(*radius > 0.0 && radius.is_finite()) {
                errs.push(SceneError::new(
                    f("radius"),
                    format!("must be > 0 m, got {radius}"),
                ));
            }
            if !pressure.is_finite() {
                errs.push(SceneError::new(
                    f("pressure"),
                    format!("must be a finite gauge pressure in Pa, got {pressure}"),
                ));
            }
            if !(*ramp_time >= 0.0 && ramp_time.is_finite()) {
                errs.push(SceneError::new(
                    f("ramp_time"),
                    format!("must be ≥ 0 s, got {ramp_time}"),
                ));
            }
        }
        errs
    }
}

/// Every component of `v` finite, else an error of `field[d]` (NaN or ±∞ would only fail as
/// a non-finite state at step 0).
fn finite3(bad: &mut impl FnMut(String, String), field: &str, v: &[f64; 3], unit: &str) {
    for (d, x) in v.iter().enumerate() {
        if !x.is_finite() {
            bad(
                format!("{field}[{d}]"),
                format!("must be a finite number ({unit}), got {x}"),
            );
        }
    }
}

/// Cell-centred f64 values per cell a fluid material stores at least (state, Lagrangian
/// values, face velocities, advection scratch).
const FLUID_F64_PER_CELL: f64 = 20.0;
/// Shared cell-centred values per cell (pressures, increment, iteration counts).
const SHARED_F64_PER_CELL: f64 = 3.5;
/// Node values per node a solid material stores (mass and five vectors).
const SOLID_F64_PER_NODE: f64 = 16.0;

impl Scene {
    /// The grid's cells along each axis, as real numbers (so a huge domain does not overflow).
    fn cells_per_axis(&self) -> [f64; 3] {
        let mut n = [1.0; 3];
        for (d, nd) in n.iter_mut().enumerate().take(self.dimension.min(3)) {
            let extent = self.domain.upper[d] - self.domain.lower[d];
            *nd = ((extent / self.reference_length) * self.resolution as f64)
                .round()
                .max(1.0);
        }
        n
    }

    /// A lower bound of the bytes the grid fields need (cells with their ghost layer, times
    /// the values every fluid, the shared fields and every solid's nodes store per cell;
    /// particles not counted).
    pub fn grid_memory_lower_bound(&self) -> f64 {
        let n = self.cells_per_axis();
        let active = self.dimension.min(3);
        let stored: f64 = (0..3)
            .map(|d| if d < active { n[d] + 2.0 } else { 1.0 })
            .product();
        let fluids = self.materials.iter().filter(|m| m.eos.is_some()).count() as f64;
        let solids = self.materials.iter().filter(|m| m.model.is_some()).count() as f64;
        let shared = if fluids > 0.0 {
            SHARED_F64_PER_CELL
        } else {
            0.0
        };
        8.0 * stored * (fluids * FLUID_F64_PER_CELL + shared + solids * SOLID_F64_PER_NODE)
    }

    /// Refuse a grid whose fields cannot fit in `machine_bytes` (before anything is
    /// allocated), naming the fields that size it.
    fn memory_check(&self, machine_bytes: Option<f64>) -> Option<SceneError> {
        let machine = machine_bytes?;
        let need = self.grid_memory_lower_bound();
        if need <= machine {
            return None;
        }
        let n = self.cells_per_axis();
        let extent: Vec<f64> = (0..3)
            .map(|d| self.domain.upper[d] - self.domain.lower[d])
            .collect();
        let gib = |b: f64| b / f64::from(1u32 << 30);
        Some(SceneError::new(
            "resolution",
            format!(
                "the grid of {:.3e} cells ({} per axis: resolution = {} cells per reference_length = {} m over domain.upper − domain.lower = {:?} m) needs at least {:.3e} GiB; this machine has {:.1} GiB",
                n.iter().product::<f64>(),
                n.iter()
                    .take(self.dimension.min(3))
                    .map(|x| format!("{x:.3e}"))
                    .collect::<Vec<_>>()
                    .join(" × "),
                self.resolution,
                self.reference_length,
                extent,
                gib(need),
                gib(machine)
            ),
        ))
    }
}

/// Physical memory of this machine (bytes), from `/proc/meminfo`; `None` where unknown.
fn machine_memory_bytes() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{BoundarySpec, Domain};

    #[test]
    fn a_grid_larger_than_the_memory_is_refused_naming_the_fields() {
        let mut s = Scene::new(
            "big",
            "",
            2,
            100,
            1.0,
            Domain {
                lower: [0.0; 3],
                upper: [1.0, 1.0, 0.0],
                boundaries: BoundarySpec::default(),
            },
            vec![],
        );
        // 102² stored cells, no material: no field values, fits anything
        assert_eq!(s.memory_check(Some(1.0)), None);
        s.materials.push(crate::scene::MaterialSpec {
            name: "gas".into(),
            density: 1.0,
            specific_heat: 716.0,
            model: None,
            eos: Some(crate::scene::LawSpec::new("ideal_gas", toml::Table::new())),
            viscosity: 0.0,
            particles_per_cell: 2,
            fill: Default::default(),
            regions: Vec::new(),
        });
        let need = 8.0 * 102.0 * 102.0 * (FLUID_F64_PER_CELL + SHARED_F64_PER_CELL);
        assert_eq!(s.grid_memory_lower_bound(), need);
        assert_eq!(s.memory_check(Some(need)), None);
        let e = s.memory_check(Some(need / 2.0)).expect("refused");
        assert_eq!(e.field, "resolution");
        assert!(
            e.message.contains("domain.upper") && e.message.contains("GiB"),
            "{e}"
        );
    }
}
