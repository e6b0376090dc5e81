//! The physical effects a scene declares. The schedule is built from them: a system exists in
//! the schedule only if an effect of the scene needs it, so an effect the scene does not use
//! costs nothing per step (no run condition is evaluated either).

use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt;

/// One physical effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    /// MPM solid mechanics (steps 1, 7, 8, 13 for solid materials).
    SolidMechanics,
    /// ICE compressible multi-material flow (steps 2–12 for fluid materials).
    FluidFlow,
    /// Inter-material momentum exchange (steps 3 and 10).
    MomentumExchange,
    /// Inter-material heat exchange (step 10).
    HeatExchange,
    /// A uniform gravitational body force.
    Gravity,
    /// Fluid viscous stress (step 7/8).
    Viscosity,
    /// Mass-proportional artificial damping of the MPM grid acceleration (quasi-static runs).
    ArtificialDamping,
    /// A specified specific power added to a fluid's internal energy (step 8).
    HeatSource,
    /// A ramped gauge pressure on a solid's surface (the scene's `[[loads]]`), added to the
    /// MPM grid acceleration as an external nodal force.
    SurfacePressure,
}

impl Effect {
    /// All effects, in declaration order.
    pub const ALL: [Effect; 9] = [
        Effect::SolidMechanics,
        Effect::FluidFlow,
        Effect::MomentumExchange,
        Effect::HeatExchange,
        Effect::Gravity,
        Effect::Viscosity,
        Effect::ArtificialDamping,
        Effect::HeatSource,
        Effect::SurfacePressure,
    ];

    /// The name used in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Effect::SolidMechanics => "solid_mechanics",
            Effect::FluidFlow => "fluid_flow",
            Effect::MomentumExchange => "momentum_exchange",
            Effect::HeatExchange => "heat_exchange",
            Effect::Gravity => "gravity",
            Effect::Viscosity => "viscosity",
            Effect::ArtificialDamping => "artificial_damping",
            Effect::HeatSource => "heat_source",
            Effect::SurfacePressure => "surface_pressure",
        }
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The set of effects of a scene.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Effects(pub BTreeSet<Effect>);

impl Effects {
    /// Build from a list.
    pub fn from_list(list: &[Effect]) -> Self {
        Self(list.iter().copied().collect())
    }

    /// Does the scene use this effect?
    pub fn has(&self, e: Effect) -> bool {
        self.0.contains(&e)
    }

    /// Names in canonical order.
    pub fn names(&self) -> Vec<String> {
        self.0.iter().map(|e| e.name().to_string()).collect()
    }
}
