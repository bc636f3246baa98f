//! Input files: the crate's one error type for bad or unreadable input (terrains, soils,
//! rovers, paths, plans, logs, networks, camera settings) and the read and parse helpers that
//! produce it. Every variant names the file and where in it.

use std::path::{Path, PathBuf};

/// Bad or unreadable input.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File that failed.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// A line of a text format is wrong.
    #[error("{path}: line {line}: {expected}")]
    Line {
        /// File.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was expected there.
        expected: String,
    },
    /// A named field has a wrong or missing value.
    #[error("{path}: field `{field}`: {expected}")]
    Field {
        /// File.
        path: PathBuf,
        /// Field name (dotted for nested fields).
        field: String,
        /// What was expected.
        expected: String,
    },
    /// A binary format is malformed.
    #[error("{path}: {msg}")]
    Format {
        /// File.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

impl InputError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn line(path: impl Into<PathBuf>, line: usize, expected: impl Into<String>) -> Self {
        Self::Line {
            path: path.into(),
            line,
            expected: expected.into(),
        }
    }
    pub(crate) fn field(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Self::Field {
            path: path.into(),
            field: field.into(),
            expected: expected.into(),
        }
    }
    pub(crate) fn format(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Self::Format {
            path: path.into(),
            msg: msg.into(),
        }
    }

    /// Wrap a TOML deserialisation error: `toml` reports the line, column and key.
    pub(crate) fn toml(path: impl Into<PathBuf>, text: &str, e: toml::de::Error) -> Self {
        let path = path.into();
        let msg = e.message().to_string();
        match e.span() {
            Some(span) => {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                Self::Line {
                    path,
                    line,
                    expected: msg,
                }
            }
            None => Self::Format { path, msg },
        }
    }
}

/// A number as an error shows it: `1e300` and `1e-30`, not hundreds of digits; plain
/// between 0.001 and a million.
pub fn shown<T: std::fmt::Display + std::fmt::LowerExp + Into<f64> + Copy>(v: T) -> String {
    let x: f64 = v.into();
    if x.is_finite() && x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Deserialise TOML text, reporting the file, the line and the dotted path of the field
/// (`height.size_m[1]`) that was wrong.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    text: &str,
) -> Result<T, InputError> {
    let de = toml::Deserializer::parse(text).map_err(|e| InputError::toml(path, text, e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        let line = inner
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        let msg = inner.message().to_string();
        match (line, field.as_str()) {
            (_, ".") | (_, "") => InputError::toml(path, text, inner),
            (Some(line), _) => InputError::Line {
                path: path.into(),
                line,
                expected: format!("field `{field}`: {msg}"),
            },
            (None, _) => InputError::field(path, field, msg),
        }
    })
}

/// Read a whole file, naming it on failure.
pub(crate) fn read_bytes(path: &std::path::Path) -> Result<Vec<u8>, InputError> {
    std::fs::read(path).map_err(|e| InputError::io(path, e))
}

/// Read a whole text file, naming it on failure.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, InputError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| InputError::format(path, format!("not UTF-8 text: {e}")))
}

/// Parse JSON, reporting the file, line and column of a syntax or type error (the file alone
/// for an error of the whole value).
pub fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, InputError> {
    serde_json::from_str(text).map_err(|e| match e.line() {
        // An error of no position (a check of the whole value, as a shard's digest): no line.
        0 => InputError::format(path, format!("{e}")),
        line => InputError::Line {
            path: PathBuf::from(path),
            line,
            expected: format!("{e}"),
        },
    })
}

/// Write `v` as pretty JSON atomically: a temporary file beside `path`, then a rename, so a
/// reader never sees half a file and an interrupted write leaves the old one.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, v: &T) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(std::io::Error::other)?;
    write_atomic(path, text.as_bytes())
}

/// Write `v` as compact JSON, streamed through a buffer to a temporary file beside `path` and
/// renamed over it (a GeoJSON of km-long candidates is hundreds of MB as pretty text).
pub fn write_json_compact_atomic<T: serde::Serialize>(path: &Path, v: &T) -> std::io::Result<()> {
    use std::io::Write;
    through_tmp(path, |tmp| {
        let mut w = std::io::BufWriter::new(std::fs::File::create(tmp)?);
        serde_json::to_writer(&mut w, v).map_err(std::io::Error::other)?;
        w.write_all(b"\n")?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()
    })
}

/// The temporary file an atomic write goes through: `path` with `.tmp` appended, in the same
/// folder so the rename cannot cross file systems.
fn tmp_beside(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    tmp.into()
}

/// Write `path` through its temporary file: `write` fills the temporary, which is then renamed
/// over `path`. Should either fail (a full disk, a write error, a rename refused), the
/// temporary is removed, so nothing half-written stays behind and `path` keeps what it had.
fn through_tmp(
    path: &Path,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = tmp_beside(path);
    let done = write(&tmp).and_then(|_| std::fs::rename(&tmp, path));
    if done.is_err() {
        // The write's error is the one to report; a temporary never created is no second one.
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Write `bytes` atomically: a temporary file beside `path` (same folder, so the rename cannot
/// cross file systems), then a rename over `path`; on failure the temporary is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    through_tmp(path, |tmp| std::fs::write(tmp, bytes))
}

/// An error and its causes joined by ": ", leaving out a cause whose text the message already
/// holds (typed errors often print their source themselves): what the `hfta` binary prints
/// after `hfta: error: `, and the message of the Python module's exceptions, so both say the
/// same thing.
pub fn error_message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.contains(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder of its own for one test.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hfta-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The files in `dir`, by name.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// A full disk: the temporary is a link to `/dev/full`, so every write to it fails with
    /// ENOSPC as on a full file system. The error comes back, the old file stays, and no
    /// temporary is left behind (a 0-byte `run.json.tmp` was).
    #[cfg(target_os = "linux")]
    #[test]
    fn a_write_that_fails_on_a_full_disk_leaves_no_temporary() {
        let dir = scratch("full");
        let path = dir.join("run.json");
        std::fs::write(&path, "old").unwrap();
        for (k, write) in [
            (|p: &Path| write_json_atomic(p, &[1.0, 2.0])) as fn(&Path) -> std::io::Result<()>,
            |p| write_json_compact_atomic(p, &[1.0, 2.0]),
            |p| write_atomic(p, b"new"),
        ]
        .into_iter()
        .enumerate()
        {
            std::os::unix::fs::symlink("/dev/full", dir.join("run.json.tmp")).unwrap();
            let e = write(&path).expect_err("a write to /dev/full fails");
            assert_eq!(e.raw_os_error(), Some(28), "writer {k}: ENOSPC, got {e}");
            assert_eq!(names(&dir), ["run.json"], "writer {k}");
            assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A rename refused (the target is a folder that holds a file) and a value that fails to
    /// serialise part way: the temporary goes too.
    #[test]
    fn a_refused_rename_or_a_failed_serialisation_leaves_no_temporary() {
        let dir = scratch("rename");
        let path = dir.join("run.json");
        std::fs::create_dir(&path).unwrap();
        std::fs::write(path.join("inside"), "x").unwrap();
        assert!(write_atomic(&path, b"new").is_err());
        assert!(write_json_atomic(&path, &1.0).is_err());
        assert_eq!(names(&dir), ["run.json"]);
        /// Serialises one element, then fails.
        struct FailsPartWay;
        impl serde::Serialize for FailsPartWay {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                use serde::ser::{Error, SerializeSeq};
                let mut seq = s.serialize_seq(None)?;
                seq.serialize_element(&"x".repeat(64))?;
                Err(S::Error::custom("no more"))
            }
        }
        let other = dir.join("other.json");
        assert!(write_json_compact_atomic(&other, &FailsPartWay).is_err());
        assert_eq!(names(&dir), ["run.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn each_cause_is_said_once_in_order() {
        let e = anyhow::Error::new(std::io::Error::other("disk full")).context("plan.json");
        assert_eq!(error_message(e.as_ref()), "plan.json: disk full");
        // A typed error that prints its source itself: the source is not said twice.
        let e = InputError::Io {
            path: "a.toml".into(),
            source: std::io::Error::other("gone"),
        };
        assert_eq!(error_message(&e), "a.toml: cannot read: gone");
    }
}
