//! What a contact law refuses: a bad field, a bad combination, an unknown coefficient.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ContactError {
    /// A field of a `[contact.SLOT]` table out of its range.
    #[error("invalid [{table}] {field} = {value} (valid: {valid})")]
    Invalid {
        table: String,
        field: String,
        value: String,
        valid: String,
    },
    /// Parts that cannot work together.
    #[error("[{table}]: {why}")]
    Combination { table: String, why: String },
    /// A coefficient a stage asked to change that the law does not have.
    #[error("the {slot} law has no coefficient `{name}` a stage may change (valid: {valid})")]
    UnknownCoefficient {
        slot: String,
        name: String,
        valid: String,
    },
}

impl ContactError {
    pub fn invalid(
        table: &str,
        field: &str,
        value: impl std::fmt::Display,
        valid: impl std::fmt::Display,
    ) -> Self {
        ContactError::Invalid {
            table: table.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            valid: valid.to_string(),
        }
    }
}

/// `Ok` when `ok`, else the refusal of `table.field = value` with its valid range.
pub fn check(
    ok: bool,
    table: &str,
    field: &str,
    value: impl std::fmt::Display,
    valid: &str,
) -> Result<(), ContactError> {
    if ok {
        Ok(())
    } else {
        Err(ContactError::invalid(table, field, value, valid))
    }
}

/// A positive, finite number.
pub fn positive(table: &str, field: &str, v: f64) -> Result<(), ContactError> {
    check(v.is_finite() && v > 0.0, table, field, v, "> 0, finite")
}
