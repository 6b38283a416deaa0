//! `cargo xtask paper-figures` killed (SIGKILL at a random point, or SIGTERM) and rerun with
//! the same arguments gives records bit-identical to an uninterrupted run's; run.json counts
//! the killed invocation's time; a second run into a running one's directory is refused.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// A tiny ensemble: N = 60, one sample of D, the cycle 1e4 -> 3.16e4 -> 1e4 (3 states).
fn start(out: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "paper-figures",
            "--grains",
            "60",
            "--samples",
            "1",
            "--protocols",
            "A,D",
            "--p-max",
            "31622.776601683792",
            "--threads",
            "1",
            "--seed",
            "5",
            "--out",
        ])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xtask binary runs")
}

fn finish(out: &Path) -> String {
    let o = start(out).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

/// records.json without the wall-clock lines (the only thing two runs may differ in).
fn records(out: &Path) -> String {
    std::fs::read_to_string(out.join("records.json"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall_seconds"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Wall seconds of an uninterrupted run, and its records.
fn reference(dir: &Path) -> (f64, String) {
    let out = dir.join("full");
    let t = Instant::now();
    finish(&out);
    (t.elapsed().as_secs_f64(), records(&out))
}

#[test]
fn killed_and_terminated_runs_resume_bit_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let (wall, full) = reference(tmp.path());
    assert!(full.contains("\"protocol\": \"D\""));

    // SIGKILL at a random point of the run (the seed is printed to reproduce a failure).
    let seed = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let fraction = 0.1 + 0.5 * (seed % 1000) as f64 / 1000.0;
    eprintln!(
        "SIGKILL after {:.0} % of {wall:.1} s (seed {seed})",
        100.0 * fraction
    );
    let killed = tmp.path().join("killed");
    let mut child = start(&killed);
    std::thread::sleep(Duration::from_secs_f64(fraction * wall));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !killed.join("records.json").exists(),
        "the run finished before the kill; the test needs a longer run"
    );
    let killed_after = fraction * wall;
    finish(&killed);
    assert!(
        full == records(&killed),
        "records differ after SIGKILL + rerun"
    );
    // The killed invocation's time is in run.json: its last heartbeat, as a piece of its own.
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(killed.join("run.json")).unwrap()).unwrap();
    let pieces = run["pieces"].as_array().unwrap();
    let outcomes: Vec<&str> = pieces
        .iter()
        .map(|p| p["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(outcomes, ["killed", "complete"], "{run}");
    let seconds: Vec<f64> = pieces
        .iter()
        .map(|p| p["wall_seconds"].as_f64().unwrap())
        .collect();
    assert!(
        (0.0..=killed_after + 1.0).contains(&seconds[0]),
        "killed after {killed_after:.2} s: {seconds:?}"
    );
    let sum = run["wall_seconds"].as_f64().unwrap();
    assert!((sum - seconds[0] - seconds[1]).abs() < 1e-9, "{run}");
    assert!(!killed.join("jobs/running.json").exists());

    // SIGTERM: the running job checkpoints and the process exits 143 saying how to resume.
    let termed = tmp.path().join("termed");
    let child = start(&termed);
    std::thread::sleep(Duration::from_secs_f64(0.25 * wall));
    let pid = child.id().to_string();
    // A second run into the same directory meanwhile is refused (exit status 2), naming the
    // first, and leaves it alone.
    let o = start(&termed).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("pid {pid}")), "{err}");
    std::thread::sleep(Duration::from_secs_f64(0.25 * wall));
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(
        err.contains("interrupted by SIGTERM") && err.contains("Resume with"),
        "{err}"
    );
    let pieces = std::fs::read_to_string(termed.join("jobs/pieces.json")).unwrap();
    assert!(pieces.contains("SIGTERM"), "{pieces}");
    let err = finish(&termed);
    assert!(
        full == records(&termed),
        "records differ after SIGTERM + rerun: {err}"
    );
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(termed.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["pieces"].as_array().unwrap().len(), 2);

    // Another size in the same directory is refused with exit status 2, naming the field.
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "paper-figures",
            "--grains",
            "70",
            "--samples",
            "1",
            "--protocols",
            "A,D",
        ])
        .args(["--p-max", "31622.776601683792", "--seed", "5", "--out"])
        .arg(&termed)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("assembly.grains"), "{err}");
}
