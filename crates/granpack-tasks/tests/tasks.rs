//! The task path against the in-process ensemble: a plan run by the local runner gathers to
//! the records of `run_ensemble_in` bit for bit (the wall-clock fields aside), finished tasks
//! are not rerun, and a C task refuses to start before its A task has finished.

use granpack_protocol::{CycleParams, EnsembleParams, Protocol, SampleResult, run_ensemble_in};
use granpack_tasks::{
    Plan, Preset, RunMeta, TaskError, TaskOutcome, gather, local, run_task, write_plan,
};
use std::sync::atomic::AtomicBool;

/// A, C, D × 2 samples at N = 60, cycle to 1e5 Pa (5 states).
fn params() -> EnsembleParams {
    let cycle = CycleParams {
        p_max: 1e5,
        ..CycleParams::default()
    };
    Preset::Quick.ensemble(
        Some(60),
        Some(2),
        vec![Protocol::A, Protocol::C, Protocol::D],
        11,
        cycle,
    )
}

/// The records as JSON without the wall-clock fields (the only thing two runs may differ in).
fn text(r: &[SampleResult]) -> String {
    serde_json::to_string_pretty(r)
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall_seconds"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn local_runner_gathers_the_in_process_records_and_finished_tasks_are_not_rerun() {
    let reference = run_ensemble_in(&params(), None, &|_| {}).unwrap();
    assert_eq!(reference.len(), 6);
    assert!(reference.iter().all(|s| s.cycle.len() == 5));

    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let meta = RunMeta {
        preset: "test".into(),
        command: "test".into(),
        commit: None,
    };
    let plan = Plan::new(params(), meta).unwrap();
    write_plan(dir, &plan).unwrap();
    let stop = AtomicBool::new(false);

    // C#0 (task 2) needs A#0 (task 0).
    let e = run_task(dir, 2, 1, &stop, &|_| {}).unwrap_err();
    assert!(
        matches!(
            e,
            TaskError::NotReady {
                index: 2,
                needs: 0,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        !dir.join("tasks/2").exists(),
        "a task that cannot start writes nothing"
    );
    assert!(matches!(gather(dir), Err(TaskError::Unfinished(v)) if v.len() == 6));

    local::run_local(dir, 2, &stop, &|_| {}).unwrap();
    let gathered = gather(dir).unwrap();
    assert_eq!(text(&gathered), text(&reference));

    // Idempotence: a finished task does nothing, and writes nothing.
    let files = |k: usize| -> Vec<(String, std::time::SystemTime)> {
        let mut v: Vec<_> = std::fs::read_dir(dir.join(format!("tasks/{k}")))
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    e.metadata().unwrap().modified().unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let before = files(3);
    let events = std::sync::atomic::AtomicUsize::new(0);
    let count = |_: &granpack_protocol::JobProgress| {
        events.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    assert_eq!(
        run_task(dir, 3, 1, &stop, &count).unwrap(),
        TaskOutcome::AlreadyDone
    );
    local::run_local(dir, 2, &stop, &count).unwrap();
    assert_eq!(events.into_inner(), 0);
    assert_eq!(files(3), before);
    assert_eq!(text(&gather(dir).unwrap()), text(&reference));

    // Out-of-range index names the allowed range.
    let e = run_task(dir, 6, 1, &stop, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("--index 6") && e.contains("0 to 5"), "{e}");
}
