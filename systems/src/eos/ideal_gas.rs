//! The ideal-gas EOS as a scene selects it: `eos = { type = "ideal_gas", gamma = 1.4 }`, with
//! c_v the material's `specific_heat`. Its parameters and their ranges are checked here; the
//! law itself is [`FluidEos::IdealGas`].

// Range checks are written `!(x > 1.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::FluidEos;
use crate::law_params::{ParamError, parse_params};
use mpmice_engine::scene::{LawSpec, MaterialSpec};
use serde::{Deserialize, Serialize};

/// The registered name.
pub const NAME: &str = "ideal_gas";

/// The parameters of `eos = { type = "ideal_gas", ... }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdealGasParams {
    /// Ratio of specific heats γ > 1.
    pub gamma: f64,
}

impl IdealGasParams {
    /// The scene spec selecting this EOS with these parameters.
    pub fn spec(&self) -> LawSpec {
        LawSpec::with_params(NAME, self)
    }
}

/// γ > 1 and finite.
pub(super) fn check_gamma(gamma: f64) -> Result<(), ParamError> {
    if !(gamma > 1.0 && gamma.is_finite()) {
        return Err(ParamError::new(
            "gamma",
            format!("must be > 1, got {gamma}"),
        ));
    }
    Ok(())
}

/// The EOS of `material` from its parameter table.
pub fn from_params(material: &MaterialSpec, params: &toml::Table) -> Result<FluidEos, ParamError> {
    let IdealGasParams { gamma } = parse_params(params)?;
    check_gamma(gamma)?;
    Ok(FluidEos::IdealGas {
        gamma,
        cv: material.specific_heat,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn material(eos: LawSpec) -> MaterialSpec {
        MaterialSpec {
            name: "gas".into(),
            density: 1.0,
            specific_heat: 717.5,
            model: None,
            eos: Some(eos),
            viscosity: 0.0,
            particles_per_cell: 2,
            fill: Default::default(),
            regions: Vec::new(),
        }
    }

    fn built(spec: LawSpec) -> Result<FluidEos, ParamError> {
        let m = material(spec);
        from_params(&m, &m.eos.as_ref().unwrap().params)
    }

    #[test]
    fn builds_ideal_gas_with_the_materials_specific_heat_and_checks_its_parameters() {
        assert_eq!(
            built(IdealGasParams { gamma: 1.4 }.spec()),
            Ok(FluidEos::IdealGas {
                gamma: 1.4,
                cv: 717.5
            })
        );
        for gamma in [1.0, f64::NAN, f64::INFINITY] {
            let e = built(IdealGasParams { gamma }.spec()).unwrap_err();
            assert_eq!(e.parameter.as_deref(), Some("gamma"), "{e:?}");
            assert!(e.message.contains("> 1"), "{e:?}");
        }
    }
}
