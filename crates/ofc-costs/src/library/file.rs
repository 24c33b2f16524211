//! The `ofc-library/1` file: an [`InitLibrary`] on disk, a short TOML header
//! (format, fingerprint, sizes) and the entries as little-endian `f64`s,
//! closed by a checksum (docs/library-format.md). A reader checks every size
//! before it allocates and every value before it keeps it.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::fingerprint::fnv1a64;
use super::{InitLibrary, LibraryEntry, LibraryFingerprint};

/// The format name in the header.
pub const LIBRARY_FORMAT: &str = "ofc-library/1";
/// The file's first eight bytes.
const MAGIC: &[u8; 8] = b"OFC-LIB\n";
/// The layout version after the magic.
const VERSION: u32 = 1;
/// The longest header a reader accepts (bytes).
const MAX_HEADER_BYTES: usize = 1 << 20;
/// The largest library file a reader accepts (bytes): 2 GiB, some 45 000
/// entries of the 7-DoF arm at K = 800.
pub const MAX_LIBRARY_BYTES: u64 = 2 << 30;
/// The most entries a library may hold.
pub const MAX_LIBRARY_ENTRIES: usize = 1_000_000;

/// Errors of a library: its file, or a task it does not fit.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    /// The file could not be read.
    #[error("cannot read library {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not a library file, or a damaged one.
    #[error("{name}: {message}")]
    Format {
        /// The file (or what the library is).
        name: String,
        /// What is wrong, with the value found.
        message: String,
    },
    /// The library was built for another arm, horizon or time step.
    #[error("{name} does not fit the task: {differences}")]
    Mismatch {
        /// The file (or what the library is).
        name: String,
        /// Each difference, both values named.
        differences: String,
    },
}

/// The header, TOML.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    entries: usize,
    /// n + 3: q0, then the target.
    key_len: usize,
    target_scale: f64,
    fingerprint: LibraryFingerprint,
}

impl InitLibrary {
    /// The library as an `ofc-library/1` file. `Err` for a library without a
    /// fingerprint (nothing was inserted) or entries that do not fit it.
    pub fn to_bytes(&self) -> Result<Vec<u8>, LibraryError> {
        let bad = |message: String| LibraryError::Format {
            name: "the library".into(),
            message,
        };
        let fp = self
            .fingerprint
            .clone()
            .ok_or_else(|| bad("an empty library has no fingerprint to write".into()))?;
        let n = fp.joint_names.len();
        let (key_len, controls) = (n + 3, fp.steps * n);
        for (i, e) in self.entries.iter().enumerate() {
            if e.key.len() != key_len || e.u.len() != controls || e.steps != fp.steps {
                return Err(bad(format!(
                    "entry {i} has {} key values and {} controls for K = {}, where the fingerprint asks for {key_len} and {controls} for K = {}",
                    e.key.len(),
                    e.u.len(),
                    e.steps,
                    fp.steps
                )));
            }
        }
        let header = toml::to_string(&Header {
            format: LIBRARY_FORMAT.into(),
            entries: self.entries.len(),
            key_len,
            target_scale: self.target_scale,
            fingerprint: fp,
        })
        .map_err(|e| bad(e.to_string()))?;
        let record = key_len + 2 + controls;
        let mut out = Vec::with_capacity(16 + header.len() + 8 * record * self.entries.len() + 8);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for e in &self.entries {
            let iterations = e.iterations as f64;
            let values = e.key.iter().chain([&e.cost, &iterations]).chain(&e.u);
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        let sum = fnv1a64(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    /// Reads an `ofc-library/1` file (`name` names it in messages): every
    /// size is checked against the file's length before anything is
    /// allocated, the checksum against the bytes, and every value for
    /// finiteness.
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Self, LibraryError> {
        let bad = |message: String| LibraryError::Format {
            name: name.into(),
            message,
        };
        if bytes.len() < 24 || &bytes[..8] != MAGIC {
            return Err(bad(format!(
                "not an {LIBRARY_FORMAT} file (it does not begin with {MAGIC:?})"
            )));
        }
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
        let version = u32_at(8);
        if version != VERSION {
            return Err(bad(format!(
                "layout version {version}; this reader knows version {VERSION}"
            )));
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        let sum = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
        if fnv1a64(body) != sum {
            return Err(bad(
                "the checksum does not match: the file is damaged or truncated".into(),
            ));
        }
        let header_len = u32_at(12) as usize;
        if header_len > MAX_HEADER_BYTES || 16 + header_len > body.len() {
            return Err(bad(format!(
                "a header of {header_len} bytes in a file of {} bytes",
                bytes.len()
            )));
        }
        let text = std::str::from_utf8(&body[16..16 + header_len])
            .map_err(|e| bad(format!("the header is not UTF-8: {e}")))?;
        let header: Header = toml::from_str(text).map_err(|e| bad(format!("header: {e}")))?;
        if header.format != LIBRARY_FORMAT {
            return Err(bad(format!(
                "format {:?}; this reader knows {LIBRARY_FORMAT:?}",
                header.format
            )));
        }
        let fp = header.fingerprint;
        let n = fp.joint_names.len();
        if n == 0 || header.key_len != n + 3 {
            return Err(bad(format!(
                "key_len = {} for {n} joints (expected n + 3)",
                header.key_len
            )));
        }
        if !(fp.dt.is_finite() && fp.dt > 0.0) || fp.steps == 0 {
            return Err(bad(format!(
                "fingerprint.steps = {}, dt = {}",
                fp.steps, fp.dt
            )));
        }
        if !header.target_scale.is_finite() || header.target_scale < 0.0 {
            return Err(bad(format!("target_scale = {}", header.target_scale)));
        }
        if header.entries > MAX_LIBRARY_ENTRIES {
            return Err(bad(format!(
                "entries = {} (at most {MAX_LIBRARY_ENTRIES})",
                header.entries
            )));
        }
        let controls = fp.steps.checked_mul(n);
        let record = controls.and_then(|c| c.checked_add(n + 5));
        let data = &body[16 + header_len..];
        let expected = record.and_then(|r| r.checked_mul(8 * header.entries));
        if expected != Some(data.len()) {
            return Err(bad(format!(
                "{} bytes of entries, where {} entries of K = {} and {n} joints take {}",
                data.len(),
                header.entries,
                fp.steps,
                expected.map_or("more than memory holds".into(), |e| e.to_string())
            )));
        }
        let (controls, record) = (controls.expect("checked"), record.expect("checked"));
        let mut entries = Vec::with_capacity(header.entries);
        for (i, chunk) in data.chunks_exact(8 * record.max(1)).enumerate() {
            let values: Vec<f64> = chunk
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect();
            if let Some(x) = values.iter().find(|x| !x.is_finite()) {
                return Err(bad(format!("entry {i} holds the value {x}")));
            }
            let iterations = values[n + 4];
            if iterations < 0.0 || iterations.fract() != 0.0 || iterations > 1e12 {
                return Err(bad(format!("entry {i}: iterations = {iterations}")));
            }
            debug_assert_eq!(values.len() - (n + 5), controls);
            entries.push(LibraryEntry {
                key: values[..n + 3].to_vec(),
                cost: values[n + 3],
                iterations: iterations as usize,
                steps: fp.steps,
                dt: fp.dt,
                u: values[n + 5..].to_vec(),
            });
        }
        Ok(Self {
            entries,
            target_scale: header.target_scale,
            fingerprint: Some(fp),
        })
    }

    /// Reads a library file (at most [`MAX_LIBRARY_BYTES`]).
    pub fn read(path: &Path) -> Result<Self, LibraryError> {
        let io = |source| LibraryError::Io {
            path: path.display().to_string(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(LibraryError::Format {
                name: path.display().to_string(),
                message: "not a regular file".into(),
            });
        }
        if meta.len() > MAX_LIBRARY_BYTES {
            return Err(LibraryError::Format {
                name: path.display().to_string(),
                message: format!("{} bytes (at most {MAX_LIBRARY_BYTES})", meta.len()),
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }
}
