//! Reading the project's input files with a bound: a regular file of at most a
//! given size, so that a misplaced argument (`/dev/zero`, a FIFO, a huge file)
//! is refused before it is read. Shared by the URDF, task, plant and experiment
//! loaders.

use std::io::Read;
use std::path::Path;

/// The largest URDF read (bytes).
pub const MAX_URDF_BYTES: u64 = 16 * 1024 * 1024;

/// Reads `path` as UTF-8 text if it is a regular file of at most `max_bytes`;
/// an `InvalidInput` error saying which rule it breaks otherwise.
pub fn read_text_file(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    if meta.len() > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} bytes, more than the {max_bytes} this file may have",
                meta.len()
            ),
        ));
    }
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(max_bytes + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("more than the {max_bytes} bytes this file may have"),
        ));
    }
    Ok(text)
}
