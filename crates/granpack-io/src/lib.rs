//! # granpack-io
//!
//! Files granpack reads and writes: versioned binary checkpoints of a whole simulation state
//! (bit-exact restart), JSON records, and atomic writes (temporary name, then rename — a
//! crash or a bad input never leaves a half-written file).
//!
//! ```
//! use granpack_io::{write_atomic, read_json, write_json};
//! let dir = std::env::temp_dir().join(format!("granpack-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("x.json");
//! write_json(&path, &vec![1.0, 2.5]).unwrap();
//! let back: Vec<f64> = read_json(&path).unwrap();
//! assert_eq!(back, vec![1.0, 2.5]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```
//!
//! ## Checkpoint format (version [`CHECKPOINT_VERSION`])
//! `b"GRANPACK"` · u32 LE format version · u64 LE payload length · u64 LE FNV-1a hash of the
//! payload · payload = postcard encoding of [`Checkpoint`]. A wrong magic, version, length or
//! hash is a clear [`IoError`], never a panic; so is a state that cannot be physical
//! ([`check::check_state`]: non-finite or absurd values, grains far outside the cell).
//!
//! ## Faults
//! [`write_atomic`] never leaves a torn file: a write error (disk full, read-only directory,
//! SIGKILL) leaves the previous version in place ([`IoError::Write`] says so); the test hook
//! [`faults::fail_writes_after`] injects a full disk. [`lock_dir`] holds an output directory
//! for one run at a time (an OS advisory lock on `DIR/granpack.lock`, released when the
//! process ends, even by SIGKILL). [`fuzz`] is the harness that throws random and mutated
//! input at every reader (tests/fuzz.rs, `cargo xtask fuzz`).

pub mod check;
pub mod exchange;
pub mod faults;
pub mod fuzz;
pub mod lammps;
mod lock;
pub mod stream;
pub mod vtk;
pub mod vtp;
pub mod xyz;

pub use exchange::{Format, ImportError, Particles, export, export_series, export_text, import};
pub use lock::{DirLock, EXCLUSIVE_LOCK_FILE, LOCK_FILE, lock_dir, lock_dir_unless_read_only};
pub use stream::{CheckpointRef, write_checkpoint_ref, write_state};

use granpack_core::Rng;
use granpack_md::SimulationState;
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Current checkpoint format version.
pub const CHECKPOINT_VERSION: u32 = 7;
const MAGIC: &[u8; 8] = b"GRANPACK";
pub(crate) const HEADER: usize = 8 + 4 + 8 + 8;

/// Errors reading or writing granpack files.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Operating-system error on a path.
    #[error("{path}: {error}")]
    Os {
        /// The file.
        path: PathBuf,
        /// The operating system's error. It is part of the message and deliberately not the
        /// error's `source()`, so that a printer of the cause chain (`{:#}`) shows it once.
        error: std::io::Error,
    },
    /// The file is not a granpack checkpoint.
    #[error("{path}: not a granpack checkpoint (bad magic bytes)")]
    NotCheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// The checkpoint was written by another format version.
    #[error("{path}: checkpoint format version {found}, this granpack reads version {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this code reads.
        expected: u32,
    },
    /// The checkpoint is truncated or its content does not match its hash.
    #[error("{path}: corrupted checkpoint ({what})")]
    Corrupted {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// Writing failed (disk full, read-only directory ...); the file's previous version, if
    /// any, is unchanged (atomic write).
    #[error(
        "{path}: could not be written ({error}); the previous version of the file, if any, is unchanged"
    )]
    Write {
        /// The file.
        path: PathBuf,
        /// The error (not a `source`: the message holds it once).
        error: std::io::Error,
    },
    /// A checkpoint decodes but its state cannot be physical (non-finite or absurd values).
    #[error("{path}: not a physical state ({what})")]
    Unphysical {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field and the grain.
        what: String,
    },
    /// Another run holds the output directory's lock.
    #[error(
        "{dir}: another granpack run is using this directory ({holder}); wait for it to end or use another directory"
    )]
    Locked {
        /// The directory.
        dir: PathBuf,
        /// Who holds it: pid, host, start time and command, as the holder wrote them.
        holder: String,
    },
    /// JSON (de)serialization error.
    #[error("{path}: {what}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// A whole run state: the simulation, the random stream and free-form metadata
/// (protocol, seed, rattler rule, stage ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The MD state (cell, grains, contact histories, time, parameters).
    pub state: SimulationState,
    /// The random stream.
    pub rng: Rng,
    /// Metadata as key/value strings.
    pub meta: BTreeMap<String, String>,
}

pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_extend(FNV_OFFSET, bytes)
}

/// The FNV-1a offset basis (the hash of no bytes).
pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// The FNV-1a hash `h` of some bytes continued over `bytes`.
#[inline]
pub(crate) fn fnv1a_extend(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The checkpoint header of a payload of `len` bytes with FNV-1a hash `hash`.
pub(crate) fn header(len: u64, hash: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&hash.to_le_bytes());
    out
}

pub(crate) fn os(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |error| IoError::Os {
        path: path.to_path_buf(),
        error,
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same directory, flushed,
/// then renamed over `path` (and the directory synced). On any error the temporary file is
/// removed and `path` keeps its previous content ([`IoError::Write`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic_with(path, |f| faults::write_all(f, bytes))
}

/// [`write_atomic`] of what `write` writes into the temporary file (through
/// [`faults::write_all`], so that the fault hooks see it).
pub(crate) fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        write(&mut f)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    } else if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // Make the rename durable; a failure here loses nothing already written.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    result.map_err(|error| IoError::Write {
        path: path.to_path_buf(),
        error,
    })
}

/// Remove the temporary files that [`write_atomic`] left in `dir` when its process was killed
/// inside a write (`.NAME.PID.tmp` of a process that no longer exists; Linux only, where
/// `/proc/PID` tells). Called by [`lock_dir`] once the directory is ours, so that checkpoints
/// interrupted again and again (Slurm requeues) do not pile up. Errors are ignored: a file
/// that cannot be removed costs only its space.
pub(crate) fn remove_stale_temporaries(dir: &Path) {
    if !cfg!(target_os = "linux") {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.strip_suffix(".tmp"))
            .and_then(|n| n.rsplit_once('.'))
            .and_then(|(_, pid)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Encode a checkpoint into bytes (header + payload).
pub fn encode_checkpoint(ckpt: &Checkpoint) -> Vec<u8> {
    let payload = postcard::to_allocvec(ckpt).expect("postcard encoding of plain data cannot fail");
    let mut out = header(payload.len() as u64, fnv1a(&payload));
    out.extend_from_slice(&payload);
    out
}

/// Decode checkpoint bytes; `path` only labels errors.
pub fn decode_checkpoint(bytes: &[u8], path: &Path) -> Result<Checkpoint, IoError> {
    let (_, hash) = check_header(bytes, bytes.len().saturating_sub(HEADER) as u64, path)?;
    let payload = &bytes[HEADER..];
    if fnv1a(payload) != hash {
        return Err(hash_mismatch(path));
    }
    let ckpt: Checkpoint = postcard::from_bytes(payload).map_err(|e| IoError::Corrupted {
        path: path.to_path_buf(),
        what: e.to_string(),
    })?;
    checked(ckpt, path)
}

/// The payload length and hash of a checkpoint whose first bytes are `head` (all of them, or
/// at least [`HEADER`]) and whose payload is `payload_len` bytes long, after checking magic,
/// version and length; `path` only labels errors.
pub(crate) fn check_header(
    head: &[u8],
    payload_len: u64,
    path: &Path,
) -> Result<(u64, u64), IoError> {
    let p = || path.to_path_buf();
    if head.len() < 8 || &head[..8] != MAGIC {
        return Err(IoError::NotCheckpoint { path: p() });
    }
    if head.len() < HEADER {
        return Err(IoError::Corrupted {
            path: p(),
            what: "truncated header".into(),
        });
    }
    let word = |r: std::ops::Range<usize>| {
        let mut b = [0u8; 8];
        b[..r.len()].copy_from_slice(&head[r]);
        u64::from_le_bytes(b)
    };
    let version = word(8..12) as u32;
    if version != CHECKPOINT_VERSION {
        return Err(IoError::Version {
            path: p(),
            found: version,
            expected: CHECKPOINT_VERSION,
        });
    }
    let (len, hash) = (word(12..20), word(20..28));
    if payload_len != len {
        return Err(IoError::Corrupted {
            path: p(),
            what: format!("payload is {payload_len} bytes, header says {len}"),
        });
    }
    Ok((len, hash))
}

/// The error of a payload whose hash is not the header's.
pub(crate) fn hash_mismatch(path: &Path) -> IoError {
    IoError::Corrupted {
        path: path.to_path_buf(),
        what: "content hash mismatch".into(),
    }
}

/// `ckpt`, if its state can be physical ([`check::check_state`]).
pub(crate) fn checked(ckpt: Checkpoint, path: &Path) -> Result<Checkpoint, IoError> {
    check::check_state(&ckpt.state).map_err(|what| IoError::Unphysical {
        path: path.to_path_buf(),
        what,
    })?;
    Ok(ckpt)
}

/// Write a checkpoint atomically, streamed ([`stream`]: no copy of the state or its bytes).
pub fn write_checkpoint(path: &Path, ckpt: &Checkpoint) -> Result<(), IoError> {
    write_checkpoint_ref(path, ckpt.as_ref())
}

/// Read a checkpoint, checking magic, version, length and hash; streamed from the file
/// ([`stream::read_checkpoint_streamed`]: no copy of its bytes in memory).
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, IoError> {
    stream::read_checkpoint_streamed(path)
}

/// Write a value as pretty JSON, atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), IoError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        what: e.to_string(),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// Read a JSON value.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, IoError> {
    let text = std::fs::read_to_string(path).map_err(os(path))?;
    serde_json::from_str(&text).map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        what: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_reference_values() {
        // Published FNV-1a 64-bit test vectors.
        assert_eq!(fnv1a(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn garbage_is_a_clear_error() {
        let p = Path::new("x.ckpt");
        assert!(matches!(
            decode_checkpoint(b"hello world", p),
            Err(IoError::NotCheckpoint { .. })
        ));
        let mut bytes = MAGIC.to_vec();
        let newer = CHECKPOINT_VERSION + 1;
        bytes.extend_from_slice(&newer.to_le_bytes());
        bytes.extend_from_slice(&[0u8; 16]);
        assert!(matches!(
            decode_checkpoint(&bytes, p),
            Err(IoError::Version { found, .. }) if found == newer
        ));
    }
}
