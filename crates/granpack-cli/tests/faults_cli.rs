//! Faults of the machine as the command line meets them: a read-only output directory (a
//! clear error naming the path, exit status 2, nothing written), and two runs started into the
//! same output directory (the second refuses, naming the first; a SIGKILLed run does not block
//! the next one).

use granpack_core::Rng;
use granpack_io::{Checkpoint, LOCK_FILE, fuzz, write_checkpoint};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn granpack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granpack"))
}

fn run(args: &[&str]) -> (i32, String) {
    let out = granpack().args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A small state with protocol metadata, as `granpack assemble` writes.
fn write_state(path: &Path) {
    let sim = fuzz::sample_simulation(4, 1);
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), "A".to_string());
    meta.insert("seed".to_string(), "1".to_string());
    let ckpt = Checkpoint {
        state: sim.state().clone(),
        rng: Rng::new(1),
        meta,
    };
    write_checkpoint(path, &ckpt).unwrap();
}

/// `dir` made read-only for this process, also as root (`chattr +i`); `None` if impossible.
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
fn a_read_only_output_directory_is_refused_naming_the_path() {
    let tmp = tempfile::tempdir().unwrap();
    let state = tmp.path().join("a.ckpt");
    write_state(&state);
    let ro = tmp.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    let Some(_guard) = ReadOnly::make(&ro) else {
        eprintln!("skipped: this process cannot make a read-only directory");
        return;
    };
    let r = ro.to_str().unwrap();
    let s = state.to_str().unwrap();
    let inside = |name: &str| ro.join(name).display().to_string();
    let (ckpt_out, xyz_out) = (inside("out.ckpt"), inside("out.xyz"));
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["assemble", "--protocol", "A", "--grains", "50", "--out", r],
            format!("--out {r}: directory is not writable"),
        ),
        (
            vec!["cycle", "--from", s, "--out", r],
            format!("--out {r}: directory is not writable"),
        ),
        (
            vec![
                "hard-spheres",
                "--grains",
                "50",
                "--phi",
                "0.3",
                "--collisions-per-grain",
                "1",
                "--out",
                r,
            ],
            format!("{r}/{LOCK_FILE}"),
        ),
        (
            vec!["step", s, "--steps", "2", "--out", &ckpt_out],
            format!("{ckpt_out}: could not be written"),
        ),
        (
            vec!["export", s, "--format", "xyz", "--out", &xyz_out],
            format!("{xyz_out}: could not be written"),
        ),
        (
            vec!["import", &xyz_out, "--format", "xyz", "--out", &ckpt_out],
            format!("{xyz_out}: No such file"),
        ),
    ];
    for (args, wanted) in &cases {
        let (code, err) = run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(wanted.as_str()),
            "{args:?}: `{wanted}` not in {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        // The operating system's message appears once, not again as the error's cause.
        for os in ["No such file", "Permission denied", "Read-only file system"] {
            assert!(
                err.matches(os).count() <= 1,
                "{args:?}: `{os}` repeated in {err}"
            );
        }
        assert_eq!(
            std::fs::read_dir(&ro).unwrap().count(),
            0,
            "{args:?} wrote into {r}"
        );
    }
    // A resumable job directory that became read-only: the lock file cannot be made.
    drop(_guard);
    std::fs::write(ro.join("job.json"), b"{}").unwrap();
    let _guard = ReadOnly::make(&ro).unwrap();
    let (code, err) = run(&["cycle", "--from", s, "--out", r]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(&format!("{r}/{LOCK_FILE}")), "{err}");
}

#[test]
fn a_second_run_into_the_same_directory_is_refused_naming_the_first() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    let state = tmp.path().join("a.ckpt");
    write_state(&state);
    // A long event-driven run holds the directory.
    let mut first = granpack()
        .args(["hard-spheres", "--grains", "4000", "--phi", "0.45"])
        .args(["--collisions-per-grain", "1000000", "--out", o])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !std::fs::read_to_string(out.join(LOCK_FILE)).is_ok_and(|s| s.ends_with('\n')) {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "first run never locked"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let hs = [
        "hard-spheres",
        "--grains",
        "50",
        "--phi",
        "0.3",
        "--collisions-per-grain",
        "1",
    ];
    let second: Vec<&str> = hs.iter().copied().chain(["--out", o]).collect();
    let s = state.to_str().unwrap();
    for args in [second.clone(), vec!["cycle", "--from", s, "--out", o]] {
        let (code, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(&format!(
                "{o}: another granpack run is using this directory (pid {} on host ",
                first.id()
            )) && err.contains(", started 20")
                && err.contains("hard-spheres --grains 4000 --phi 0.45"),
            "{args:?}: {err}"
        );
        assert!(!out.join("hard-spheres.json").exists() && !out.join("job.json").exists());
    }
    // SIGKILL: the OS drops the lock with the process; the next run goes through.
    first.kill().unwrap();
    first.wait().unwrap();
    let (code, err) = run(&second);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("hard-spheres.json").exists());
}
