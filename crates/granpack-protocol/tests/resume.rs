//! Interrupted ensembles resume bit-exactly (in process: the stop flag is raised by the progress
//! callback after a chosen number of equilibrium checks, as a signal handler would raise it).

use granpack_protocol::{
    AssemblyParams, CycleParams, EnsembleDir, EnsembleParams, JobEvent, Protocol, ProtocolError,
    SampleResult, run_ensemble_in,
};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

fn params() -> EnsembleParams {
    EnsembleParams {
        protocols: vec![Protocol::A, Protocol::C],
        samples: 1,
        seed: 3,
        assembly: AssemblyParams {
            grains: 60,
            ..AssemblyParams::default()
        },
        // 1e4 -> 3.16e4 -> 1e4: 3 states.
        cycle: Some(CycleParams {
            p_max: 10f64.powf(4.5),
            ..CycleParams::default()
        }),
    }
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

/// Run in `out`, raising the stop flag after `stop_after` equilibrium checks (never if `None`);
/// returns the result and the number of checks seen.
fn run(out: &Path, stop_after: Option<usize>) -> (Result<Vec<SampleResult>, ProtocolError>, usize) {
    let stop = AtomicBool::new(false);
    let checks = AtomicUsize::new(0);
    let dir = EnsembleDir { out, stop: &stop };
    let r = run_ensemble_in(&params(), Some(&dir), &|jp| {
        if let JobEvent::Check(_) = jp.event {
            let n = checks.fetch_add(1, Ordering::Relaxed) + 1;
            if stop_after.is_some_and(|k| n >= k) {
                stop.store(true, Ordering::Relaxed);
            }
        }
    });
    (r, checks.load(Ordering::Relaxed))
}

#[test]
fn interrupted_ensemble_resumes_bit_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let full_dir = tmp.path().join("full");
    let (full, checks) = run(&full_dir, None);
    let full = full.unwrap();
    assert_eq!(full.len(), 2);
    assert!(full.iter().all(|s| s.cycle.len() == 3));
    assert!(checks > 100, "{checks} checks");

    // Stop at several points spread over the run (each piece stops at most one poll, 20
    // checks, after the flag), resume until done.
    let cut = tmp.path().join("cut");
    let mut pieces = 0;
    let mut stop_after = checks / 7;
    let result = loop {
        pieces += 1;
        let (r, seen) = run(&cut, Some(stop_after));
        match r {
            Ok(r) => break r,
            Err(e) => {
                assert!(e.is_interrupted(), "{e}");
                assert!(
                    seen >= stop_after,
                    "stopped before the flag: {seen} < {stop_after}"
                );
            }
        }
        stop_after += checks / 5;
        assert!(pieces < 20, "no progress");
    };
    assert!(
        pieces >= 3,
        "only {pieces} pieces: the test did not interrupt"
    );
    assert_eq!(text(&full), text(&result));
    // The per-state checkpoints are bit-identical too.
    for job in ["A-0", "C-0"] {
        for k in 0..3 {
            let name = format!("state-{k:02}.ckpt");
            let a = std::fs::read(full_dir.join("jobs").join(job).join(&name)).unwrap();
            let b = std::fs::read(cut.join("jobs").join(job).join(&name)).unwrap();
            assert!(a == b, "{job}/{name} differs");
        }
    }

    // The stage logs: the same stages with the same steps, each with the CPU time of its
    // thread (summed over the pieces where the stage was interrupted).
    for job in ["A-0", "C-0"] {
        let log = |d: &Path| -> Vec<serde_json::Value> {
            let t = std::fs::read_to_string(d.join("jobs").join(job).join("stages.json")).unwrap();
            serde_json::from_str(&t).unwrap()
        };
        let (a, b) = (log(&full_dir), log(&cut));
        let key = |v: &[serde_json::Value]| -> Vec<(String, u64)> {
            v.iter()
                .map(|e| {
                    (
                        e["name"].as_str().unwrap().to_string(),
                        e["steps"].as_u64().unwrap(),
                    )
                })
                .collect()
        };
        assert_eq!(key(&a), key(&b), "{job}: stage logs differ");
        for e in a.iter().chain(&b) {
            let cpu = e["cpu_seconds"]
                .as_f64()
                .expect("cpu_seconds in the stage log");
            assert!(cpu >= 0.0, "{e}");
        }
        let busy: f64 = a.iter().map(|e| e["cpu_seconds"].as_f64().unwrap()).sum();
        assert!(busy > 0.0, "{job}: no CPU time logged");
    }

    // A finished directory is reused: no MD stage runs again, same records.
    let (again, checks_again) = run(&cut, None);
    assert_eq!(checks_again, 0);
    assert_eq!(text(&again.unwrap()), text(&full));

    // Other parameters in the same directory are refused, naming the field.
    let stop = AtomicBool::new(false);
    let mut other = params();
    other.assembly.grains = 70;
    let e = run_ensemble_in(
        &other,
        Some(&EnsembleDir {
            out: &cut,
            stop: &stop,
        }),
        &|_| {},
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("assembly.grains") && msg.contains("60 there, 70 now"),
        "{msg}"
    );
}
