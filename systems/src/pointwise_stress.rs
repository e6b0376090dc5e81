//! The interface between a stress law evaluated pointwise at one particle and the particle
//! update of step 13 that evaluates it in its own pass over the particles (see
//! [`crate::mpm::g2p`]). A constitutive model in [`crate::models`] implements
//! [`PointwiseStress`] when its stress depends only on the particle's F, L, σ^n and Δt;
//! neither module has to know the other's internals.

use bevy_ecs::component::{Component, Mutable};
use glam::DMat3;

/// What a pointwise stress law sees at one particle: the state the particle update of step 13
/// has just produced, and the stress of the step before.
#[derive(Clone, Copy, Debug)]
pub struct PointState<'a> {
    /// F_p^{n+1}.
    pub def_grad: &'a DMat3,
    /// L_p = Σ_i v*_i ⊗ ∇S_ip of this step (zero in the evaluation at setup).
    pub vel_grad: &'a DMat3,
    /// σ_p^n.
    pub stress: &'a DMat3,
    /// The step that produced F_p^{n+1} (0 at setup).
    pub dt: f64,
}

/// A model whose stress at a particle depends only on that particle's F, L, σ^n and Δt (no
/// other per-particle history). It is evaluated inside the particle update of step 13, in
/// the same pass over the particles, instead of in a system of its own (one pass over the
/// particle columns less per step). Register it with
/// [`ModelRegistry::register_pointwise`](crate::models::ModelRegistry::register_pointwise);
/// its [`ConstitutiveModel::update_stress`](crate::models::ConstitutiveModel::update_stress)
/// (used once at setup) can simply call
/// [`update_stress_pointwise`](crate::models::update_stress_pointwise).
pub trait PointwiseStress: Component<Mutability = Mutable> + Send + Sync + 'static {
    /// σ_p^{n+1}.
    fn stress_at(&self, s: PointState) -> DMat3;

    /// Does the law have a strain-energy function ([`PointwiseStress::energy_density`])? The
    /// particle update then sums the stored energy in its pass for the energy budget of
    /// `mpm::sanity`; a law without one leaves the budget unchecked.
    const HAS_STRAIN_ENERGY: bool = false;

    /// Stored (strain) energy per unit reference volume ψ(F) (J/m³), written from the law's
    /// own energy function (not derived from its stress formula), so the energy budget checks
    /// the stress update instead of repeating it.
    fn energy_density(&self, _def_grad: &DMat3) -> f64 {
        0.0
    }

    /// σ_p^{n+1} and ψ(F_p^{n+1}) together, as the particle update asks for them: a law may
    /// share the kinematics both start from (e.g. the strain), but ψ must stay its own energy
    /// function. Bitwise the pair ([`Self::stress_at`], [`Self::energy_density`]).
    #[inline(always)]
    fn stress_and_energy_at(&self, s: PointState) -> (DMat3, f64) {
        (self.stress_at(s), self.energy_density(s.def_grad))
    }
}
