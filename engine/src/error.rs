//! Error types: scene validation errors name the field and the allowed range; run-time
//! failures name the step, the material and the cell or particle.

use thiserror::Error;

/// A problem in a scene description.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{field}: {message}")]
pub struct SceneError {
    /// Dotted path of the offending field, e.g. `materials[1].density`.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl SceneError {
    /// New error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Several scene problems reported at once.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("invalid scene:\n{}", .0.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n"))]
pub struct SceneErrors(pub Vec<SceneError>);

/// A failure during a run: which step, which material, which cell or particle, which invariant.
#[derive(Debug, Clone, Error, PartialEq, serde::Serialize, serde::Deserialize)]
#[error("timestep {step_index} (t = {time:.6e} s), in step set `{set}`: {message}")]
pub struct RunFailure {
    /// Timestep number (0-based) at which the failure was detected.
    pub step_index: u64,
    /// Simulated time at the start of that step.
    pub time: f64,
    /// Name of the step set that detected it.
    pub set: String,
    /// Diagnosis (material, cell/particle, invariant, value).
    pub message: String,
}
