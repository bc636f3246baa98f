//! A controller setting out of range, named as a rover file names it: the one error of the
//! follower's settings and the controller's timing.

/// A follower setting out of range: the setting (as a rover file names it) and what was
/// expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field}: expected {expected}")]
pub struct SettingError {
    /// The setting, e.g. `follower.rate_hz`.
    pub field: &'static str,
    /// What was expected, with the value given.
    pub expected: String,
}

impl SettingError {
    /// The setting `field` and what it expected.
    pub fn new(field: &'static str, expected: String) -> Self {
        Self { field, expected }
    }
}
