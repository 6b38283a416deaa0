//! The plan on a real Slurm cluster (slurmctld + slurmd; `.ci/run` starts a one-node cluster
//! on 127.0.0.1 and sets GRANPACK_SLURM=1 and SLURM_CONF): `bash DIR/slurm/submit.sh`
//! submits the job arrays and the gather job; the gathered records equal the in-process
//! ensemble's bit for bit, also when a running task is stopped by `scancel --signal=TERM`
//! (its batch script then requeues it). Without a cluster the tests say why in one line and pass, unless
//! GRANPACK_SLURM=1 (CI), where a cluster that does not answer fails them.

mod common;
use common::*;
use granpack_protocol::{Protocol, SampleResult};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Whether a cluster answers; panics if none does and GRANPACK_SLURM=1.
fn cluster() -> bool {
    let required = std::env::var("GRANPACK_SLURM").is_ok_and(|v| v == "1");
    let why = match Command::new("sinfo").args(["-h", "-o", "%T"]).output() {
        Err(e) => format!("sinfo not runnable ({e})"),
        Ok(o) if !o.status.success() => format!(
            "sinfo failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Ok(o) if String::from_utf8_lossy(&o.stdout).trim().is_empty() => "no node".into(),
        Ok(_) => return true,
    };
    assert!(
        !required,
        "GRANPACK_SLURM=1 but the Slurm cluster does not answer: {why}"
    );
    println!("skipped: no Slurm cluster ({why}; .ci/run starts one)");
    false
}

fn run(cmd: &str, args: &[&str]) -> String {
    let o = Command::new(cmd).args(args).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{cmd} {args:?}: {out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// `scontrol show job ID`'s JobState and ExitCode (`None` once the controller forgot it).
fn job_state(id: &str) -> Option<(String, String)> {
    let o = Command::new("scontrol")
        .args(["show", "job", id])
        .output()
        .unwrap();
    let t = String::from_utf8_lossy(&o.stdout);
    let field = |k: &str| {
        t.split_whitespace()
            .find_map(|w| w.strip_prefix(k))
            .map(str::to_string)
    };
    Some((field("JobState=")?, field("ExitCode=")?))
}

/// Wait until job `id` is in one of `states`, failing after `secs` with the job's and the
/// plan's logs.
fn wait_for(id: &str, states: &[&str], secs: u64, dir: &Path) -> String {
    let t0 = Instant::now();
    loop {
        if let Some((s, code)) = job_state(id) {
            if states.contains(&s.as_str()) {
                return code;
            }
            if t0.elapsed() > Duration::from_secs(secs) {
                panic!(
                    "job {id}: {s} (exit {code}) after {secs} s, wanted {states:?}\n{}",
                    logs(dir)
                );
            }
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

fn logs(dir: &Path) -> String {
    let mut s = run("squeue", &["-a"]);
    if let Ok(rd) = std::fs::read_dir(dir.join("logs")) {
        for e in rd.flatten() {
            s += &format!(
                "--- {}\n{}",
                e.path().display(),
                std::fs::read_to_string(e.path()).unwrap_or_default()
            );
        }
    }
    s
}

/// Plan `protocols` × `samples` with the Slurm scripts and submit it; returns the plan
/// directory's job ids (first array, [C array,] gather).
fn submit(dir: &Path, protocols: &str, samples: usize) -> Vec<String> {
    plan(
        dir,
        protocols,
        samples,
        &["--emit", "slurm", "--throttle", "2"],
    );
    let out = run(
        "bash",
        &[&dir.join("slurm/submit.sh").display().to_string()],
    );
    let ids: Vec<String> = out.split_whitespace().map(str::to_string).collect();
    println!("submitted {protocols} x {samples}: jobs {ids:?}");
    ids
}

#[test]
fn slurm_job_arrays_gather_the_in_process_records() {
    if !cluster() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("plan");
    let t0 = Instant::now();
    let ids = submit(&dir, "A,C,D", 2);
    assert_eq!(ids.len(), 3, "tasks, C tasks, gather: {ids:?}");
    // The reference runs here while the cluster runs the tasks.
    let reference = in_process(&[Protocol::A, Protocol::C, Protocol::D], 2);
    let code = wait_for(&ids[2], &["COMPLETED", "FAILED", "CANCELLED"], 300, &dir);
    assert_eq!(code, "0:0", "gather: {}", logs(&dir));
    println!(
        "slurm: 6 tasks and the gather job done in {:.0} s",
        t0.elapsed().as_secs_f64()
    );
    let records: Vec<SampleResult> = read(&dir.join("records.json"));
    assert_eq!(text(&records), text(&reference));
    assert!(dir.join("REPORT.md").exists());
}

#[test]
fn slurm_task_stopped_by_sigterm_and_requeued_ends_with_the_same_records() {
    if !cluster() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("plan");
    let ids = submit(&dir, "A,C", 1);
    // The reference runs on another thread while the cluster runs the tasks.
    let reference = std::thread::spawn(|| in_process(&[Protocol::A, Protocol::C], 1));
    assert_eq!(ids.len(), 3, "{ids:?}");
    let a_task = format!("{}_0", ids[0]);
    // Wait until A's task is inside its run (its first MD stage finished), then TERM it.
    let t0 = Instant::now();
    while !dir.join("tasks/0/stages.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(180),
            "task 0 did not start\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Only the job step gets the signal (as with the time-limit warning): the task checkpoints
    // and exits 143, and the batch script requeues the element itself.
    run("scancel", &["--signal=TERM", &a_task]);
    let code = wait_for(&ids[2], &["COMPLETED", "FAILED", "CANCELLED"], 420, &dir);
    assert_eq!(code, "0:0", "gather: {}", logs(&dir));
    let shown = run("scontrol", &["show", "job", &a_task]);
    assert!(
        shown.split_whitespace().any(|w| w == "Restarts=1"),
        "the stopped task was requeued once: {shown}"
    );
    let pieces: Vec<serde_json::Value> = read(&dir.join("tasks/0/pieces.json"));
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    assert_eq!(pieces[0]["outcome"], "interrupted", "{pieces:?}");
    assert_eq!(pieces[1]["outcome"], "complete");
    let records: Vec<SampleResult> = read(&dir.join("records.json"));
    assert_eq!(text(&records), text(&reference.join().unwrap()));
}
