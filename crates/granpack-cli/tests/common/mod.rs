//! Shared by the task tests: the small plan (A, C, D × 2 samples at N = 60, cycle to 1e5 Pa),
//! its in-process reference, and record comparison.
#![allow(dead_code)]

use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams, Protocol, SampleResult};
use std::path::Path;
use std::process::Command;

pub const BIN: &str = env!("CARGO_BIN_EXE_granpack");
pub const SEED: u64 = 21;

/// The flags of `granpack plan` for the small plan with `protocols` and `samples`.
pub fn plan_flags(protocols: &str, samples: usize) -> Vec<String> {
    [
        "--grains",
        "60",
        "--p-max",
        "1e5",
        "--seed",
        &SEED.to_string(),
        "--samples",
        &samples.to_string(),
        "--protocols",
        protocols,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The same ensemble as `plan_flags`, for the in-process run.
pub fn params(protocols: &[Protocol], samples: usize) -> EnsembleParams {
    EnsembleParams {
        protocols: protocols.to_vec(),
        samples,
        seed: SEED,
        assembly: AssemblyParams {
            grains: 60,
            seed: SEED,
            ..AssemblyParams::default()
        },
        cycle: Some(CycleParams {
            p_max: 1e5,
            ..CycleParams::default()
        }),
    }
}

/// The in-process ensemble's records (granpack_protocol::run_ensemble_in, in memory).
pub fn in_process(protocols: &[Protocol], samples: usize) -> Vec<SampleResult> {
    granpack_protocol::run_ensemble_in(&params(protocols, samples), None, &|_| {}).unwrap()
}

/// Records as JSON without the wall-clock fields (the only thing two runs may differ in).
pub fn text<T: serde::Serialize>(r: &T) -> String {
    serde_json::to_string_pretty(r)
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall_seconds"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Read a JSON file.
pub fn read<T: serde::de::DeserializeOwned>(p: &Path) -> T {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap()
}

/// Run `granpack ARGS`, returning (status code, stdout + stderr).
pub fn granpack(args: &[&str]) -> (i32, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// `granpack plan --out DIR` with the small plan's flags and `extra`.
pub fn plan(dir: &Path, protocols: &str, samples: usize, extra: &[&str]) {
    let mut args = vec![
        "plan".to_string(),
        "--out".into(),
        dir.display().to_string(),
    ];
    args.extend(plan_flags(protocols, samples));
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, out) = granpack(&a);
    assert_eq!(code, 0, "{out}");
}
