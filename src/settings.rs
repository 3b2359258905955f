//! What every settings table shares: the error of one field, and the range check.
//!
//! Each settings struct ([`crate::plan::settings::PlanSettings`],
//! [`crate::simulate::SimSettings`], [`crate::check::CheckSettings`]) owns its defaults and a
//! `validate` that returns a [`FieldError`]; the scenario loader only parses and turns a
//! field's name into a file position.

use crate::format;

/// A field of a settings table that is out of range: which one (name within the table, and
/// the array index or joint where there is one) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    /// Key within the table (`control_rate`).
    pub field: &'static str,
    /// Array index (0-based) within the field, where the field is an array.
    pub index: Option<usize>,
    /// What was expected and what was found.
    pub message: String,
}

impl FieldError {
    /// An error of `field`.
    pub fn new(field: &'static str, message: String) -> Self {
        Self {
            field,
            index: None,
            message,
        }
    }

    /// The same error, at array index `i` of the field.
    pub fn at(mut self, i: usize) -> Self {
        self.index = Some(i);
        self
    }
}

/// `value` must be finite and in `[lo, hi]` (shown in `unit`).
pub fn in_range(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), FieldError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        return Ok(());
    }
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    Err(FieldError::new(
        field,
        format!(
            "expected a number from {} to {}{unit}, got {}",
            format::num(lo),
            format::num(hi),
            format::num(value)
        ),
    ))
}
