//! `granpack plan / task / gather / run-tasks` as processes: a task SIGKILLed mid-run and
//! rerun, or stopped by SIGTERM (exit status 143) and rerun, ends with the record of an
//! uninterrupted one; gather writes paper-figures' outputs with the in-process records; bad
//! input exits with status 2, names the field and writes nothing.

mod common;
use common::*;
use granpack_protocol::{Protocol, SampleResult};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Start `granpack task DIR --index 0`, wait until its first MD stage has finished (its
/// stage log exists), then send `signal`; returns the exit status.
fn interrupt_task(dir: &Path, signal: &str) -> i32 {
    let mut child = Command::new(BIN)
        .args(["task", &dir.display().to_string(), "--index", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let log = dir.join("tasks/0/stages.json");
    let t0 = Instant::now();
    while !log.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no stage finished in 120 s"
        );
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the task ended ({s}) before it could be interrupted");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    let ok = Command::new("kill")
        .args(["-s", signal, &pid])
        .status()
        .unwrap();
    assert!(ok.success());
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    status.code().unwrap_or(128 + status.signal().unwrap_or(0))
}

#[test]
fn killed_or_terminated_task_reruns_to_the_uninterrupted_record() {
    let reference = in_process(&[Protocol::A], 1);
    let tmp = tempfile::tempdir().unwrap();
    for (signal, expected) in [("KILL", 128 + 9), ("TERM", 143)] {
        let dir = tmp.path().join(signal);
        plan(&dir, "A", 1, &[]);
        assert_eq!(
            interrupt_task(&dir, signal),
            expected,
            "SIGKILL / SIGTERM exit status"
        );
        assert!(
            !dir.join("tasks/0/result.json").exists(),
            "{signal}: the task finished anyway"
        );
        if signal == "TERM" {
            let pieces: Vec<serde_json::Value> = read(&dir.join("tasks/0/pieces.json"));
            assert_eq!(pieces[0]["outcome"], "interrupted");
        }
        let (code, out) = granpack(&["task", &dir.display().to_string(), "--index", "0"]);
        assert_eq!(code, 0, "{out}");
        let r: SampleResult = read(&dir.join("tasks/0/result.json"));
        assert_eq!(text(&[r]), text(&reference), "{signal}");
        // A second run does nothing.
        let (code, out) = granpack(&["task", &dir.display().to_string(), "--index", "0"]);
        assert_eq!(code, 0);
        assert!(out.contains("nothing to do"), "{out}");
    }
}

#[test]
fn run_tasks_then_gather_writes_the_paper_figures_outputs() {
    // (A, C, D x 2 samples through the library: crates/granpack-tasks/tests/tasks.rs.)
    let reference = in_process(&[Protocol::A, Protocol::C], 1);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("plan");
    plan(&dir, "A,C", 1, &[]);
    let d = dir.display().to_string();
    let (code, out) = granpack(&["gather", &d]);
    assert_eq!(code, 3, "gather before the tasks: {out}");
    assert!(out.contains("2 task(s) not finished"), "{out}");
    let (code, out) = granpack(&["run-tasks", &d, "--jobs", "2"]);
    assert_eq!(code, 0, "{out}");
    let (code, out) = granpack(&["gather", &d]);
    assert_eq!(code, 0, "{out}");
    let records: Vec<SampleResult> = read(&dir.join("records.json"));
    assert_eq!(text(&records), text(&reference));
    for f in ["REPORT.md", "run.json"] {
        assert!(dir.join(f).exists(), "{f} missing: {out}");
    }
    // Tables and figures are those of the in-process records (paper-figures' write_all on
    // them), byte for byte; records.csv, run.json and REPORT.md carry wall-clock times.
    let direct = tmp.path().join("direct");
    std::fs::create_dir_all(&direct).unwrap();
    let info: granpack_report::RunInfo = read(&dir.join("run.json"));
    let written = granpack_report::write_all(&direct, &reference, &info).unwrap();
    let mut compared = 0;
    for p in written {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if ["records.csv", "records.json", "run.json", "REPORT.md"].contains(&name.as_str()) {
            continue;
        }
        let (a, b) = (
            std::fs::read(&p).unwrap(),
            std::fs::read(dir.join(&name)).unwrap(),
        );
        assert!(a == b, "{name} differs from the in-process run's");
        compared += 1;
    }
    assert_eq!(compared, 6, "table1.md, table1.csv and four figures");
}

#[test]
fn bad_input_exits_2_names_the_field_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bad");
    let d = dir.display().to_string();
    for (args, field) in [
        (vec!["--protocols", "A,X"], "protocol"),
        (vec!["--grains", "10"], "grains"),
        (vec!["--samples", "0"], "samples"),
        (vec!["--p-max=-1"], "p_max"),
        (vec!["--rate-cap", "fast"], "proportional:BAND:FAR"),
        (vec!["--emit", "slurm", "--throttle", "0"], "throttle"),
    ] {
        let mut a = vec!["plan", "--out", &d];
        a.extend(args.iter());
        let (code, out) = granpack(&a);
        assert_eq!(code, 2, "{args:?}: {out}");
        assert!(out.contains(field), "{args:?}: {out}");
        assert!(!dir.exists(), "{args:?}: wrote {d}");
    }
    let (code, out) = granpack(&["task", &d, "--index", "0"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("plan.json"), "{out}");
    plan(&dir, "D", 1, &[]);
    let (code, out) = granpack(&["task", &d, "--index", "1"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("--index 1") && out.contains("0 to 0"), "{out}");
    let (code, out) = granpack(&["task", &d]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("SLURM_ARRAY_TASK_ID"), "{out}");
    // Another ensemble in the same directory is refused.
    let mut a = vec!["plan".to_string(), "--out".into(), d.clone()];
    a.extend(plan_flags("A", 1));
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (code, out) = granpack(&a);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("params.protocols[0] differs"), "{out}");
}
