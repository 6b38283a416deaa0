//! What a report states about the run that made its records (`run.json`).

use granpack_protocol::CycleParams;

/// What the report states about the run (also written as `run.json`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    /// Preset name.
    pub preset: String,
    /// Grains per sample.
    pub grains: usize,
    /// Samples per protocol.
    pub samples: usize,
    /// Worker threads.
    pub threads: usize,
    /// Cores of the machine.
    pub cores: usize,
    /// Seed of sample 0.
    pub seed: u64,
    /// Wall time of the ensemble (s).
    pub wall_seconds: f64,
    /// Command line.
    pub command: String,
    /// Commit of the code of the last piece (absent from older runs).
    #[serde(default)]
    pub commit: Option<String>,
    /// Cycle parameters of the run (absent from the `run.json` of older runs).
    #[serde(default)]
    pub cycle: Option<CycleParams>,
    /// The pieces the run was made in (one per invocation; several when it was interrupted
    /// and resumed); `wall_seconds` is their sum. Empty in the `run.json` of older runs.
    #[serde(default)]
    pub pieces: Vec<RunPiece>,
}

/// One invocation of a (possibly resumed) run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunPiece {
    /// Wall seconds of the piece.
    pub wall_seconds: f64,
    /// `complete`, the signal that interrupted it (`SIGINT`, `SIGTERM`), `failed` (a job's
    /// error), or `killed` (it ended without recording itself: the time is that of its last
    /// heartbeat, `granpack_scene::pieces`).
    pub outcome: String,
    /// Worker threads of the piece.
    pub threads: usize,
    /// Commit of the code that ran the piece (`git describe --always --dirty`; absent from
    /// older runs, `unknown` outside a git checkout).
    #[serde(default)]
    pub commit: Option<String>,
    /// CPU seconds of the process during the piece (user + system; absent from older runs).
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
    /// Load average (1 min) of the machine at the end of the piece.
    #[serde(default)]
    pub load_average: Option<f64>,
}
