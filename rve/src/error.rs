//! Errors the engine reports instead of panicking or producing NaN.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    #[error("invalid {field}: {value} (valid: {valid})")]
    Invalid {
        field: String,
        value: f64,
        valid: String,
    },
    #[error(
        "time step dt = {dt:.6e} exceeds the limit {limit:.6e} (contact duration t_c = {contact_time:.6e} for the lightest pair){}",
        if *overridable { "; lower dt, or set allow_large_dt to accept down to t_c/10" } else { "" }
    )]
    TimeStepTooLarge {
        dt: f64,
        limit: f64,
        contact_time: f64,
        overridable: bool,
    },
    #[error(
        "the cell has become too small: its narrowest perpendicular width {width:.6e} must exceed {required:.6e} (twice the largest interaction range plus skin), so that a pair touches through one periodic image only; either the loading squeezed or stretched the cell that far (a strain or pressure too large for the sample), or the sample has too few particles"
    )]
    CellTooSmall { width: f64, required: f64 },
    #[error("the simulation became unstable at step {step}: {what}")]
    Unstable { step: u64, what: String },
    #[error(
        "the spheres did not separate within {contact_times} contact durations: the law \
         keeps them together (adhesion above its sticking threshold) or is overdamped"
    )]
    NotSeparated { contact_times: u64 },
    /// A checkpoint that cannot be restored (damaged, or of another law).
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

impl EngineError {
    pub fn invalid(field: &str, value: f64, valid: &str) -> Self {
        EngineError::Invalid {
            field: field.to_string(),
            value,
            valid: valid.to_string(),
        }
    }
}
