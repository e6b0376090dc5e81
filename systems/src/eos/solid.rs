//! The volumetric equation of state of an MPM solid, as the equilibration-pressure step
//! (paper step 2) asks it of every material: isothermal, in the solid's current
//! micro-density. Each constitutive model supplies one
//! ([`ConstitutiveModel::eos`](crate::models::ConstitutiveModel::eos)).

use bevy_ecs::component::Component;
use serde::{Deserialize, Serialize};

/// The volumetric (isothermal) equation of state of a solid, in its current micro-density,
/// as the equilibrium-pressure step needs it. Pressures are absolute: p = p_ref + gauge.
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolidEos {
    /// Which volumetric law.
    pub kind: SolidEosKind,
    /// Bulk modulus K (Pa).
    pub bulk_modulus: f64,
    /// Reference density ρ₀ (kg/m³).
    pub density0: f64,
    /// Below ρ₀, use p = p_ref (ρ/ρ₀)^(K/p_ref) so the pressure stays positive in tension.
    pub modified: bool,
}

/// Volumetric laws of [`SolidEos`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolidEosKind {
    /// p = p_ref + K(1 − ρ₀/ρ).
    Linear,
    /// p = p_ref + ½K(ρ/ρ₀ − ρ₀/ρ) (compressible neo-Hookean, J = ρ₀/ρ).
    NeoHookean,
}

impl SolidEos {
    /// Absolute pressure p and dp/dρ at micro-density ρ.
    pub fn pressure(&self, rho: f64, p_ref: f64) -> (f64, f64) {
        let (k, r0) = (self.bulk_modulus, self.density0);
        if self.modified && rho < r0 {
            let n = k / p_ref;
            let p = p_ref * (rho / r0).powf(n);
            return (p, n * p / rho);
        }
        match self.kind {
            SolidEosKind::Linear => (p_ref + k * (1.0 - r0 / rho), k * r0 / (rho * rho)),
            SolidEosKind::NeoHookean => {
                let j = r0 / rho;
                (
                    p_ref + 0.5 * k * (rho / r0 - j),
                    0.5 * k / r0 * (1.0 + j * j),
                )
            }
        }
    }

    /// Micro-density ρ at absolute pressure p (inverse of [`SolidEos::pressure`]).
    pub fn density(&self, p: f64, p_ref: f64) -> f64 {
        let (k, r0) = (self.bulk_modulus, self.density0);
        let g = p - p_ref;
        if self.modified && g < 0.0 {
            return r0 * (p.max(0.0) / p_ref).powf(p_ref / k);
        }
        match self.kind {
            SolidEosKind::Linear => r0 / (1.0 - g / k),
            // ½K(x − 1/x) = g with x = ρ/ρ₀  ⇒  x = (g + √(g² + K²))/K
            SolidEosKind::NeoHookean => r0 * (g + (g * g + k * k).sqrt()) / k,
        }
    }

    /// Squared sound speed used for compressibility κ = v/c²: K/ρ (as the reference does).
    pub fn sound_speed_sq(&self, rho: f64) -> f64 {
        self.bulk_modulus / rho
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solid_eos_inverts_itself_on_both_branches() {
        for kind in [SolidEosKind::Linear, SolidEosKind::NeoHookean] {
            for modified in [false, true] {
                let eos = SolidEos {
                    kind,
                    bulk_modulus: 117e9,
                    density0: 8900.0,
                    modified,
                };
                for p in [5e4, 2e5, 1e6, 1e9] {
                    let rho = eos.density(p, 101325.0);
                    let (p2, dpdrho) = eos.pressure(rho, 101325.0);
                    assert!(
                        (p2 - p).abs() <= 1e-9 * p.max(1e5),
                        "{kind:?} {modified} {p} {p2}"
                    );
                    let h = rho * 1e-9;
                    let fd = (eos.pressure(rho + h, 101325.0).0
                        - eos.pressure(rho - h, 101325.0).0)
                        / (2.0 * h);
                    assert!(
                        (fd - dpdrho).abs() < 1e-5 * dpdrho,
                        "{kind:?} {modified} {fd} {dpdrho}"
                    );
                }
            }
        }
    }
}
