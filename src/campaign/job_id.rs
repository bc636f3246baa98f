//! A campaign job's id: the name of its result file in the campaign folder, so it is confined
//! to a charset that cannot leave that folder (no `/`, no `..`, nothing hidden). Every id a
//! campaign holds was checked when it was made or read back: an `expansion.json` whose id
//! is `../../escaped` is refused when read, never written through.

use serde::{Deserialize, Serialize};

/// Longest id, bytes (a file name stays well under the usual 255).
pub const MAX_LEN: usize = 200;

/// A job id: 1 to [`MAX_LEN`] ASCII letters, digits, `-` and `_`.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct JobId(String);

/// An id outside the charset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "a job id of 1 to {MAX_LEN} ASCII letters, digits, `-` and `_` (the name of its result file \
     in the campaign folder), got `{0}`"
)]
pub struct BadJobId(pub String);

impl JobId {
    /// `s` as an id, if it is in the charset.
    pub fn new(s: impl Into<String>) -> Result<Self, BadJobId> {
        let s = s.into();
        let ok = !s.is_empty()
            && s.len() <= MAX_LEN
            && s.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if ok { Ok(Self(s)) } else { Err(BadJobId(s)) }
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for JobId {
    type Error = BadJobId;
    fn try_from(s: String) -> Result<Self, BadJobId> {
        Self::new(s)
    }
}

impl From<JobId> for String {
    fn from(id: JobId) -> Self {
        id.0
    }
}

impl std::fmt::Display for JobId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_that_could_name_another_file_are_refused() {
        assert!(JobId::new("hemisphere-p00-rocky8-s1-c64-i1").is_ok());
        for bad in [
            "",
            "../../escaped",
            "a/b",
            "..",
            ".hidden",
            "a b",
            "é",
            "a\\b",
        ] {
            assert!(JobId::new(bad).is_err(), "{bad}");
        }
        assert!(JobId::new("x".repeat(MAX_LEN)).is_ok());
        assert!(JobId::new("x".repeat(MAX_LEN + 1)).is_err());
        let e = serde_json::from_str::<JobId>("\"../../escaped\"").unwrap_err();
        assert!(e.to_string().contains("../../escaped"), "{e}");
    }
}
