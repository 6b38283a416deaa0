//! Faults of the machine: a full disk during a checkpoint write, SIGKILL during checkpoint
//! writes, a read-only directory, a second run into a locked directory, a checkpoint of
//! another format version. Helper processes are this test binary re-run on an ignored test.

use granpack_core::Rng;
use granpack_io::{
    CHECKPOINT_VERSION, Checkpoint, EXCLUSIVE_LOCK_FILE, IoError, LOCK_FILE, faults, fuzz,
    lock_dir, lock_dir_unless_read_only, read_checkpoint, write_checkpoint,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn checkpoint(counter: u64, pad: usize) -> Checkpoint {
    let sim = fuzz::sample_simulation(4, 1);
    let mut meta = BTreeMap::new();
    meta.insert("counter".to_string(), counter.to_string());
    // Padding makes the file large enough that a kill lands inside a write.
    meta.insert("pad".to_string(), "x".repeat(pad));
    Checkpoint {
        state: sim.state().clone(),
        rng: Rng::new(counter),
        meta,
    }
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn a_full_disk_during_a_checkpoint_write_keeps_the_previous_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("current.ckpt");
    let old = checkpoint(1, 0);
    write_checkpoint(&path, &old).unwrap();
    let new = checkpoint(2, 100_000);
    // The disk fills after 50 kB of the ~120 kB new checkpoint.
    faults::fail_writes_after(Some(50_000));
    let e = write_checkpoint(&path, &new).unwrap_err();
    faults::fail_writes_after(None);
    let msg = e.to_string();
    assert!(matches!(e, IoError::Write { .. }), "{msg}");
    assert!(
        msg.contains("current.ckpt")
            && msg.contains("no space left on device")
            && msg.contains("previous version of the file, if any, is unchanged"),
        "{msg}"
    );
    assert_eq!(read_checkpoint(&path).unwrap(), old);
    assert!(
        leftovers(dir.path()).is_empty(),
        "{:?}",
        leftovers(dir.path())
    );
    // Space again: the write goes through.
    write_checkpoint(&path, &new).unwrap();
    assert_eq!(read_checkpoint(&path).unwrap(), new);
}

#[test]
fn a_checkpoint_of_another_version_names_both_versions() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.ckpt");
    write_checkpoint(&path, &checkpoint(1, 0)).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    for v in [CHECKPOINT_VERSION - 1, CHECKPOINT_VERSION + 1] {
        bytes[8..12].copy_from_slice(&v.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let e = read_checkpoint(&path).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "checkpoint format version {v}, this granpack reads version {CHECKPOINT_VERSION}"
            )) && e.contains("old.ckpt"),
            "{e}"
        );
    }
}

/// A helper process: writes ever newer checkpoints to `$GRANPACK_FAULT_WRITER` until killed.
#[test]
#[ignore = "helper process of sigkill_during_checkpoint_writes_never_leaves_a_torn_file"]
fn helper_checkpoint_writer() {
    let path = PathBuf::from(std::env::var("GRANPACK_FAULT_WRITER").unwrap());
    let start: u64 = std::env::var("GRANPACK_FAULT_START")
        .unwrap()
        .parse()
        .unwrap();
    for counter in start.. {
        write_checkpoint(&path, &checkpoint(counter, 4_000_000)).unwrap();
    }
}

/// A helper process: holds the lock of `$GRANPACK_FAULT_LOCK` until killed.
#[test]
#[ignore = "helper process of a_second_run_is_refused_naming_the_first"]
fn helper_lock_holder() {
    let dir = PathBuf::from(std::env::var("GRANPACK_FAULT_LOCK").unwrap());
    faults::pretend_flock_unsupported(std::env::var_os("GRANPACK_FAULT_NO_FLOCK").is_some());
    let _lock = lock_dir(&dir).unwrap();
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

fn helper(test: &str, env: &[(&str, String)]) -> Child {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([
        test,
        "--exact",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().unwrap()
}

#[test]
fn sigkill_during_checkpoint_writes_never_leaves_a_torn_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("current.ckpt");
    write_checkpoint(&path, &checkpoint(0, 4_000_000)).unwrap();
    let mut rng = Rng::new(99);
    let mut last = 0u64;
    let mut advanced = 0;
    let mut kills = 0;
    // Even kills fall at a random time (before the first write ends, or after a few); odd
    // kills follow the writer's temporary file, so that they land inside a write however the
    // machine's load stretches the process start and the writes. At least 12 kills, and more
    // (at most 48) until some came after a finished write and some landed inside one.
    while kills < 12 || (kills < 48 && (advanced == 0 || leftovers(dir.path()).is_empty())) {
        let mut child = helper(
            "helper_checkpoint_writer",
            &[
                ("GRANPACK_FAULT_WRITER", path.display().to_string()),
                ("GRANPACK_FAULT_START", (last + 1).to_string()),
            ],
        );
        if kills % 2 == 0 {
            std::thread::sleep(Duration::from_millis(20 + rng.below(400)));
        } else {
            let tmp = dir.path().join(format!(".current.ckpt.{}.tmp", child.id()));
            let t0 = Instant::now();
            while !tmp.exists() && t0.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
        // The file is always a whole checkpoint: the old one or a newer one.
        let back = read_checkpoint(&path).unwrap_or_else(|e| panic!("torn checkpoint: {e}"));
        let counter: u64 = back.meta["counter"].parse().unwrap();
        assert!(counter >= last, "{counter} < {last}");
        assert_eq!(back, checkpoint(counter, 4_000_000));
        advanced += usize::from(counter > last);
        last = counter;
    }
    // The kills landed both between and during writes: the helper did write new versions.
    assert!(advanced > 0, "no kill came after a finished write");
    // A writer killed inside a write leaves its hidden temporary file (one per killed
    // process), never a torn checkpoint; some kills must have landed inside a write.
    let torn_temps = leftovers(dir.path());
    for name in &torn_temps {
        assert!(
            name.starts_with(".current.ckpt.") && name.ends_with(".tmp"),
            "{name}"
        );
    }
    eprintln!(
        "{kills} kills: {advanced} after a new version was written, {} inside a write",
        torn_temps.len()
    );
    assert!(!torn_temps.is_empty(), "no kill landed inside a write");
}

#[test]
fn a_second_run_is_refused_naming_the_first_and_a_killed_run_frees_the_directory() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = helper(
        "helper_lock_holder",
        &[("GRANPACK_FAULT_LOCK", dir.path().display().to_string())],
    );
    let lock_file = dir.path().join(LOCK_FILE);
    wait_for_holder(&lock_file);
    let e = lock_dir(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, IoError::Locked { .. }), "{msg}");
    assert!(
        msg.contains(&format!("pid {} on host ", child.id()))
            && msg.contains(", started 20")
            && msg.contains("helper_lock_holder")
            && msg.contains("another granpack run is using this directory"),
        "{msg}"
    );
    child.kill().unwrap(); // SIGKILL: the OS drops the lock with the process
    child.wait().unwrap();
    let lock = lock_dir(dir.path()).unwrap();
    let text = std::fs::read_to_string(&lock_file).unwrap();
    assert!(
        text.starts_with(&format!("pid {} ", std::process::id())),
        "{text}"
    );
    drop(lock);
}

/// Make `dir` read-only for this process, also as root (`chattr +i`); `None` if impossible.
struct ReadOnly(PathBuf, bool);

impl ReadOnly {
    fn make(dir: &Path) -> Option<ReadOnly> {
        use std::os::unix::fs::PermissionsExt;
        let writable = || {
            let p = dir.join(".probe");
            let ok = std::fs::write(&p, b"").is_ok();
            let _ = std::fs::remove_file(&p);
            ok
        };
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o555)).unwrap();
        if !writable() {
            return Some(ReadOnly(dir.to_path_buf(), false));
        }
        let immutable = Command::new("chattr")
            .arg("+i")
            .arg(dir)
            .status()
            .is_ok_and(|s| s.success());
        let guard = ReadOnly(dir.to_path_buf(), immutable);
        (!writable()).then_some(guard)
    }
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        use std::os::unix::fs::PermissionsExt;
        if self.1 {
            let _ = Command::new("chattr").arg("-i").arg(&self.0).status();
        }
        let _ = std::fs::set_permissions(&self.0, std::fs::Permissions::from_mode(0o755));
    }
}

#[test]
fn a_read_only_directory_is_a_clear_error_and_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.ckpt");
    let old = checkpoint(1, 0);
    write_checkpoint(&path, &old).unwrap();
    let Some(_ro) = ReadOnly::make(dir.path()) else {
        eprintln!("skipped: this process cannot make a read-only directory");
        return;
    };
    let e = write_checkpoint(&path, &checkpoint(2, 0)).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, IoError::Write { .. }) && msg.contains(&path.display().to_string()),
        "{msg}"
    );
    assert_eq!(read_checkpoint(&path).unwrap(), old);
    let e = lock_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains(LOCK_FILE), "{e}");
    // A read-only job directory can still be read: the lenient lock steps aside.
    assert!(lock_dir_unless_read_only(dir.path()).unwrap().is_none());
}

/// Waits until `file` holds a whole holder line.
fn wait_for_holder(file: &Path) {
    let t0 = Instant::now();
    while !std::fs::read_to_string(file).is_ok_and(|s| s.ends_with('\n')) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "helper never locked"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn without_flock_the_exclusive_file_refuses_a_second_run_and_a_killed_holder_is_taken_over() {
    faults::pretend_flock_unsupported(true);
    let dir = tempfile::tempdir().unwrap();
    let excl = dir.path().join(EXCLUSIVE_LOCK_FILE);
    let mut child = helper(
        "helper_lock_holder",
        &[
            ("GRANPACK_FAULT_LOCK", dir.path().display().to_string()),
            ("GRANPACK_FAULT_NO_FLOCK", "1".to_string()),
        ],
    );
    wait_for_holder(&excl);
    let e = lock_dir(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, IoError::Locked { .. }), "{msg}");
    assert!(
        msg.contains(&format!("pid {} on host ", child.id())) && msg.contains("helper_lock_holder"),
        "{msg}"
    );
    // SIGKILL: nothing removes the file, but its pid is gone on this host.
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(excl.exists());
    let lock = lock_dir(dir.path()).unwrap();
    let text = std::fs::read_to_string(&excl).unwrap();
    assert!(
        text.starts_with(&format!("pid {} on host ", std::process::id())),
        "{text}"
    );
    drop(lock);
    assert!(!excl.exists(), "the exclusive file outlived its lock");
    faults::pretend_flock_unsupported(false);
}

/// A helper process: at `$GRANPACK_FAULT_START` (ms since the epoch) try the lock of
/// `$GRANPACK_FAULT_LOCK` once without flock, pausing 0.3 s before a takeover; on success write `won.PID` there, hold the lock
/// for 2 s and exit 0; exit 3 when refused.
#[test]
#[ignore = "helper process of without_flock_runs_taking_over_a_dead_holder_together_get_one_lock"]
fn helper_lock_once() {
    let dir = PathBuf::from(std::env::var("GRANPACK_FAULT_LOCK").unwrap());
    let start: u128 = std::env::var("GRANPACK_FAULT_START")
        .unwrap()
        .parse()
        .unwrap();
    faults::pretend_flock_unsupported(true);
    // Every run pauses between judging the holder dead and taking its file over.
    faults::delay_takeover(Some(Duration::from_millis(300)));
    let now = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis()
    };
    while now() < start {
        std::hint::spin_loop();
    }
    match lock_dir(&dir) {
        Ok(lock) => {
            std::fs::write(dir.join(format!("won.{}", std::process::id())), "").unwrap();
            std::thread::sleep(Duration::from_secs(2));
            drop(lock);
            std::process::exit(0);
        }
        Err(IoError::Locked { .. }) => std::process::exit(3),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn without_flock_runs_taking_over_a_dead_holder_together_get_one_lock() {
    // The file of a run of this host that is gone: the pid of a finished child.
    let mut dead = Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    for round in 0..3 {
        let dir = tempfile::tempdir().unwrap();
        let excl = dir.path().join(EXCLUSIVE_LOCK_FILE);
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
        std::fs::write(
            &excl,
            format!(
                "pid {pid} on host {}, started 2026-12-17T00:00:00Z: granpack run\n",
                host.trim()
            ),
        )
        .unwrap();
        // Six runs released at the same instant, 0.5 s after they were started.
        let start = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis()
            + 500;
        let children: Vec<Child> = (0..6)
            .map(|_| {
                helper(
                    "helper_lock_once",
                    &[
                        ("GRANPACK_FAULT_LOCK", dir.path().display().to_string()),
                        ("GRANPACK_FAULT_START", start.to_string()),
                    ],
                )
            })
            .collect();
        let codes: Vec<i32> = children
            .into_iter()
            .map(|mut c| c.wait().unwrap().code().unwrap_or(-1))
            .collect();
        let winners = std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with("won.")
            })
            .count();
        assert_eq!(
            (winners, codes.iter().filter(|&&c| c == 0).count()),
            (1, 1),
            "round {round}: exit codes {codes:?}"
        );
        assert!(codes.iter().all(|&c| c == 0 || c == 3), "{codes:?}");
        assert!(!excl.exists(), "the winner's file outlived its lock");
    }
}

#[test]
fn without_flock_a_holder_on_another_host_is_refused_naming_the_file_to_remove() {
    faults::pretend_flock_unsupported(true);
    let dir = tempfile::tempdir().unwrap();
    let excl = dir.path().join(EXCLUSIVE_LOCK_FILE);
    let line =
        "pid 1 on host node-that-is-not-this-one, started 2026-12-17T00:00:00Z: granpack run\n";
    std::fs::write(&excl, line).unwrap();
    let e = lock_dir(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("node-that-is-not-this-one")
            && msg.contains("has no flock")
            && msg.contains(&format!("remove {}", excl.display())),
        "{msg}"
    );
    // The other host's file is left alone.
    assert_eq!(std::fs::read_to_string(&excl).unwrap(), line);
    faults::pretend_flock_unsupported(false);
}

#[test]
fn taking_the_lock_removes_the_temporary_files_of_killed_writers_only() {
    let dir = tempfile::tempdir().unwrap();
    // A process that has ended: its pid names no process any more.
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    let stale = dir.path().join(format!(".current.ckpt.{dead}.tmp"));
    let mine = dir
        .path()
        .join(format!(".state-03.ckpt.{}.tmp", std::process::id()));
    let other = dir.path().join("notes.tmp");
    for p in [&stale, &mine, &other] {
        std::fs::write(p, b"partial").unwrap();
    }
    let _lock = lock_dir(dir.path()).unwrap();
    assert!(!stale.exists(), "a dead writer's temporary file stayed");
    assert!(
        mine.exists(),
        "this process's own temporary file was removed"
    );
    assert!(
        other.exists(),
        "a file not of the atomic writer's pattern was removed"
    );
}
