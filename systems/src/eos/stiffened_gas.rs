//! The stiffened-gas EOS as a scene selects it:
//! `eos = { type = "stiffened_gas", gamma = 4.4, p_inf = 6e8 }`, with c_v the material's
//! `specific_heat`. Its parameters and their ranges are checked here; the law itself is
//! [`FluidEos::StiffenedGas`].

// Range checks are written `!(x >= 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::FluidEos;
use super::ideal_gas::check_gamma;
use crate::law_params::{ParamError, parse_params};
use mpmice_engine::scene::{LawSpec, MaterialSpec};
use serde::{Deserialize, Serialize};

/// The registered name.
pub const NAME: &str = "stiffened_gas";

/// The parameters of `eos = { type = "stiffened_gas", ... }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffenedGasParams {
    /// γ > 1.
    pub gamma: f64,
    /// Stiffening pressure p∞ ≥ 0 (Pa).
    pub p_inf: f64,
}

impl StiffenedGasParams {
    /// The scene spec selecting this EOS with these parameters.
    pub fn spec(&self) -> LawSpec {
        LawSpec::with_params(NAME, self)
    }
}

/// The EOS of `material` from its parameter table.
pub fn from_params(material: &MaterialSpec, params: &toml::Table) -> Result<FluidEos, ParamError> {
    let StiffenedGasParams { gamma, p_inf } = parse_params(params)?;
    check_gamma(gamma)?;
    if !(p_inf >= 0.0) {
        return Err(ParamError::new(
            "p_inf",
            format!("must be ≥ 0 Pa, got {p_inf}"),
        ));
    }
    Ok(FluidEos::StiffenedGas {
        gamma,
        p_inf,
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
    fn builds_stiffened_gas_with_the_materials_specific_heat_and_checks_its_parameters() {
        assert_eq!(
            built(
                StiffenedGasParams {
                    gamma: 4.4,
                    p_inf: 6e8
                }
                .spec()
            ),
            Ok(FluidEos::StiffenedGas {
                gamma: 4.4,
                p_inf: 6e8,
                cv: 717.5
            })
        );
        let e = built(
            StiffenedGasParams {
                gamma: 0.9,
                p_inf: 6e8,
            }
            .spec(),
        )
        .unwrap_err();
        assert_eq!(e.parameter.as_deref(), Some("gamma"), "{e:?}");
        for p_inf in [-1.0, f64::NAN] {
            let e = built(StiffenedGasParams { gamma: 4.4, p_inf }.spec()).unwrap_err();
            assert_eq!(e.parameter.as_deref(), Some("p_inf"), "{e:?}");
            assert!(e.message.contains("≥ 0 Pa"), "{e:?}");
        }
    }
}
