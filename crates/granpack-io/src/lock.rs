//! One run at a time in an output directory: an OS advisory lock (`flock` on Unix,
//! `LockFileEx` on Windows, through `std::fs::File::try_lock`) on `DIR/granpack.lock`. The
//! holder writes its pid, host, start time and command into the file, so a second run is
//! refused with [`IoError::Locked`] naming the first. The operating system drops the lock when
//! the process ends, however it ends (SIGKILL, a Slurm requeue, a power cut of the node), so a
//! stale lock file never blocks a later run; the file itself stays (removing it would let a
//! third run lock a fresh file while a second still waits on the old one).
//!
//! Taking the lock also removes the temporary files of atomic writes that a killed process
//! left in the directory (`crate::remove_stale_temporaries`).
//!
//! Within one process the lock is shared: locking a directory this process already holds
//! returns the same lock (the command line takes it before opening a job directory, which
//! takes it again).
//!
//! Some cluster file systems do not implement `flock` (Lustre mounted without `-o flock`,
//! some NFS set-ups): the call fails with "not supported" or "no locks available". There the
//! lock falls back to a file created exclusively (`O_EXCL`, which these file systems do
//! honour), `DIR/granpack.lock.excl`, naming the holder the same way and removed when the lock
//! is dropped. A process that dies without dropping it (SIGKILL, a crashed node) leaves the
//! file behind: a later run on the same host sees that the recorded pid is gone and takes the
//! lock over (of several runs doing so at once, the one that creates
//! `granpack.lock.excl.takeover` exclusively removes the dead holder's file; the others are
//! refused); a run on another host cannot check, and is refused with a message that names the
//! holder and the file to remove once that run is known to have ended.

use crate::IoError;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, Weak};

/// The lock file's name inside a locked directory.
pub const LOCK_FILE: &str = "granpack.lock";

/// The lock file of the fallback where the file system has no `flock` (see the module docs).
pub const EXCLUSIVE_LOCK_FILE: &str = "granpack.lock.excl";

/// A held directory lock; the lock is released when the last clone is dropped.
#[derive(Debug, Clone)]
pub struct DirLock {
    _held: Arc<Held>,
}

#[derive(Debug)]
struct Held {
    dir: PathBuf,
    _file: File,
    /// The fallback's exclusive file, removed on drop (`None` under `flock`).
    exclusive: Option<PathBuf>,
}

impl Drop for Held {
    fn drop(&mut self) {
        if let Some(p) = &self.exclusive {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The directories this process holds.
static HELD: Mutex<Vec<Weak<Held>>> = Mutex::new(Vec::new());

/// Lock the existing directory `dir` for this run. Refused with [`IoError::Locked`] if another
/// process holds it, and with [`IoError::Os`] naming the lock file if it cannot be created
/// (a read-only directory).
pub fn lock_dir(dir: &Path) -> Result<DirLock, IoError> {
    let key = dir.canonicalize().map_err(crate::os(dir))?;
    let mut held = HELD.lock().unwrap_or_else(|p| p.into_inner());
    held.retain(|w| w.strong_count() > 0);
    if let Some(h) = held.iter().filter_map(Weak::upgrade).find(|h| h.dir == key) {
        return Ok(DirLock { _held: h });
    }
    let path = key.join(LOCK_FILE);
    // No truncation before the lock is ours: the file names the holder.
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(crate::os(&path))?;
    let tried = if crate::faults::flock_is_unsupported() {
        Err(TryLockError::Error(std::io::ErrorKind::Unsupported.into()))
    } else {
        file.try_lock()
    };
    let me = format!(
        "pid {} on host {}, started {}: {}\n",
        std::process::id(),
        host(),
        utc_now(),
        std::env::args().collect::<Vec<_>>().join(" ")
    );
    let mut exclusive = None;
    match tried {
        Ok(()) => {}
        Err(TryLockError::Error(e)) if no_flock(&e) => {
            exclusive = Some(lock_exclusively(dir, &key, &me)?);
        }
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            return Err(IoError::Locked {
                dir: dir.to_path_buf(),
                holder: if holder.is_empty() {
                    "a run that has not yet written its name".into()
                } else {
                    holder.to_string()
                },
            });
        }
        Err(TryLockError::Error(e)) => return Err(crate::os(&path)(e)),
    }
    (|| {
        file.set_len(0)?;
        file.rewind()?;
        file.write_all(me.as_bytes())?;
        file.sync_all()
    })()
    .map_err(crate::os(&path))?;
    let h = Arc::new(Held {
        dir: key,
        _file: file,
        exclusive,
    });
    held.push(Arc::downgrade(&h));
    crate::remove_stale_temporaries(&h.dir);
    Ok(DirLock { _held: h })
}

/// [`lock_dir`], except that a directory this process cannot write to (permissions, a
/// read-only file system) gives `Ok(None)`: such a directory can still be read (the results of
/// a finished job), and nothing can be written into it that a lock would protect.
pub fn lock_dir_unless_read_only(dir: &Path) -> Result<Option<DirLock>, IoError> {
    match lock_dir(dir) {
        Ok(l) => Ok(Some(l)),
        Err(IoError::Os { error, .. })
            if matches!(
                error.kind(),
                std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// `flock` is not implemented by the file system: "not supported", or on Linux ENOLCK
/// ("no locks available", NFS without a lock manager).
fn no_flock(e: &std::io::Error) -> bool {
    const ENOLCK: i32 = 37;
    e.kind() == std::io::ErrorKind::Unsupported
        || (cfg!(target_os = "linux") && e.raw_os_error() == Some(ENOLCK))
}

/// The fallback lock: create `DIR/granpack.lock.excl` exclusively and write `me` into it.
/// A file left by a dead process of this host is taken over; one of another host refuses.
fn lock_exclusively(dir: &Path, key: &Path, me: &str) -> Result<PathBuf, IoError> {
    let path = key.join(EXCLUSIVE_LOCK_FILE);
    for _ in 0..2 {
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                f.write_all(me.as_bytes())
                    .and_then(|()| f.sync_all())
                    .map_err(crate::os(&path))?;
                return Ok(path);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                if holder_is_dead_here(holder) {
                    // Left by a killed run of this host: take it over (once), unless another
                    // run is doing so.
                    crate::faults::takeover_pause();
                    if take_over(&path, holder) {
                        continue;
                    }
                    break;
                }
                return Err(IoError::Locked {
                    dir: dir.to_path_buf(),
                    holder: format!(
                        "{} (this file system has no flock: if that run has ended, remove {})",
                        if holder.is_empty() {
                            "a run that has not yet written its name"
                        } else {
                            holder
                        },
                        path.display()
                    ),
                });
            }
            Err(e) => return Err(crate::os(&path)(e)),
        }
    }
    Err(IoError::Locked {
        dir: dir.to_path_buf(),
        holder: format!(
            "another run is taking {p} over at the same time (if none is, remove {p}.takeover)",
            p = path.display()
        ),
    })
}

/// Remove the exclusive file at `path` if it still is the dead holder's `stale` line. Only the
/// run that creates `PATH.takeover` exclusively may do so, and it reads the file again first:
/// of several runs taking a dead holder's file over at once, one removes it, and none removes
/// the file of a run that took it over before it. `false`: another run is taking it over.
fn take_over(path: &Path, stale: &str) -> bool {
    let mut right = path.as_os_str().to_owned();
    right.push(".takeover");
    let right = PathBuf::from(right);
    if OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&right)
        .is_err()
    {
        return false;
    }
    if std::fs::read_to_string(path).is_ok_and(|now| now.trim() == stale) {
        let _ = std::fs::remove_file(path);
    }
    let _ = std::fs::remove_file(&right);
    true
}

/// The holder line names a process of this host that no longer exists (Linux: no `/proc/PID`).
fn holder_is_dead_here(holder: &str) -> bool {
    let mut words = holder.split_whitespace();
    let (Some("pid"), Some(pid), Some("on"), Some("host"), Some(h)) = (
        words.next(),
        words.next().and_then(|p| p.parse::<u32>().ok()),
        words.next(),
        words.next(),
        words.next(),
    ) else {
        return false;
    };
    cfg!(target_os = "linux")
        && h.trim_end_matches(',') == host()
        && pid != std::process::id()
        && !Path::new(&format!("/proc/{pid}")).exists()
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// The current UTC time as `YYYY-MM-DDThh:mm:ssZ`.
fn utc_now() -> String {
    utc(std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()))
}

/// Seconds since 1970-01-01T00:00:00Z as `YYYY-MM-DDThh:mm:ssZ`.
fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86400) as i64, secs % 86400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_in_this_process_is_shared_and_released_with_the_last() {
        let d = tempfile::tempdir().unwrap();
        let a = lock_dir(d.path()).unwrap();
        let b = lock_dir(d.path()).unwrap();
        let text = std::fs::read_to_string(d.path().join(LOCK_FILE)).unwrap();
        assert!(
            text.starts_with(&format!("pid {} on host ", std::process::id())),
            "{text}"
        );
        // Another open file description of the same file cannot lock it while we hold it.
        let other = File::open(d.path().join(LOCK_FILE)).unwrap();
        assert!(matches!(other.try_lock(), Err(TryLockError::WouldBlock)));
        drop(a);
        assert!(matches!(other.try_lock(), Err(TryLockError::WouldBlock)));
        drop(b);
        other.try_lock().unwrap();
    }

    #[test]
    fn utc_dates_match_python_calendar_timegm() {
        // Reference values from Python's calendar.timegm.
        assert_eq!(utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc(951_868_799), "2000-02-29T23:59:59Z");
        assert_eq!(utc(946_598_400), "1999-12-31T00:00:00Z");
        assert_eq!(utc(1_797_513_605), "2026-12-17T13:20:05Z");
    }
}
