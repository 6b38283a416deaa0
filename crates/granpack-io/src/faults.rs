//! Test hooks for machine faults: make the atomic writer ([`crate::write_atomic`]) of the
//! calling thread run out of disk space after a number of bytes, as a full file system does
//! (a size-limited file system cannot be mounted without root privileges in CI); make the
//! directory lock of the calling thread meet a file system without `flock` (Lustre without
//! `-o flock`), which cannot be mounted in CI either, and widen its takeover window.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("granpack-faults-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("x.json");
//! granpack_io::write_json(&path, &[1.0]).unwrap();
//! granpack_io::faults::fail_writes_after(Some(3));
//! let e = granpack_io::write_json(&path, &[2.0]).unwrap_err();
//! granpack_io::faults::fail_writes_after(None);
//! assert!(e.to_string().contains("no space left on device"), "{e}");
//! // The previous version is intact.
//! assert_eq!(granpack_io::read_json::<Vec<f64>>(&path).unwrap(), vec![1.0]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::cell::Cell;
use std::io::Write;

thread_local! {
    /// Bytes the calling thread may still write through the atomic writer (`None`: no limit).
    static BUDGET: Cell<Option<u64>> = const { Cell::new(None) };
    /// The calling thread's directory locks find `flock` unsupported.
    static NO_FLOCK: Cell<bool> = const { Cell::new(false) };
    /// Pause of the calling thread's lock fallback before it takes over a dead holder's file.
    static TAKEOVER_DELAY: Cell<Option<std::time::Duration>> = const { Cell::new(None) };
}

/// From now on, on the calling thread, [`crate::lock_dir`] finds `flock` unsupported, as on a
/// file system without it, and takes its exclusive-file fallback (`false` undoes it).
pub fn pretend_flock_unsupported(yes: bool) {
    NO_FLOCK.with(|b| b.set(yes));
}

pub(crate) fn flock_is_unsupported() -> bool {
    NO_FLOCK.with(Cell::get)
}

/// From now on, on the calling thread, the lock fallback waits `delay` between finding that
/// the exclusive file's holder is dead and taking the file over, so that several runs doing it
/// at once meet in the window a real race has (`None` undoes it).
pub fn delay_takeover(delay: Option<std::time::Duration>) {
    TAKEOVER_DELAY.with(|d| d.set(delay));
}

pub(crate) fn takeover_pause() {
    if let Some(d) = TAKEOVER_DELAY.with(Cell::get) {
        std::thread::sleep(d);
    }
}

/// From now on, on the calling thread, the atomic writer stores at most `bytes` more bytes and
/// then fails with `ErrorKind::StorageFull` ("no space left on device"); `None` lifts the limit.
pub fn fail_writes_after(bytes: Option<u64>) {
    BUDGET.with(|b| b.set(bytes));
}

/// `w.write_all(bytes)` within the calling thread's budget.
pub(crate) fn write_all(w: &mut impl Write, bytes: &[u8]) -> std::io::Result<()> {
    match BUDGET.with(Cell::get) {
        None => w.write_all(bytes),
        Some(left) => {
            let n = (bytes.len() as u64).min(left) as usize;
            w.write_all(&bytes[..n])?;
            BUDGET.with(|b| b.set(Some(left - n as u64)));
            if n < bytes.len() {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::StorageFull,
                    "no space left on device (injected by granpack_io::faults)",
                ));
            }
            Ok(())
        }
    }
}
