//! The pieces of a run: one [`RunPiece`] per invocation in `pieces.json` (an ensemble's
//! `OUT/jobs/`, a task's `tasks/K/`), so that the reported wall time is the sum of everything
//! the run cost, however often it was interrupted.
//!
//! An invocation that ends by itself (complete, SIGINT/SIGTERM, a failed job) appends its piece
//! when it ends. One that is killed (SIGKILL, an ended session, a node failure, the OOM killer,
//! Slurm's kill after the grace time) cannot, so while it runs it keeps its piece so far in
//! `running.json` beside, rewritten atomically when it starts, at every finished stage
//! ([`Running::on_event`]) and every [`HEARTBEAT`] ([`Running::beating`]): the next
//! invocation, once it holds the directory's lock, finds the file and appends it as a piece
//! with the outcome [`KILLED`], short of the true time by at most one heartbeat.

use crate::RunPiece;
use granpack_io::IoError;
use granpack_protocol::{JobEvent, JobProgress};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// File of the finished pieces inside `OUT/jobs/`.
pub const PIECES_FILE: &str = "pieces.json";

/// File of the running piece inside `OUT/jobs/` (absent between invocations unless the last
/// one was killed).
pub const RUNNING_FILE: &str = "running.json";

/// Interval of the running piece's rewrites between finished stages.
pub const HEARTBEAT: Duration = Duration::from_secs(10);

/// Outcome of a piece found in [`RUNNING_FILE`]: its invocation ended without recording itself.
pub const KILLED: &str = "killed";

/// Outcome of a piece whose ensemble failed (an error of a job; finished jobs are kept).
pub const FAILED: &str = "failed";

/// The finished pieces of the run in `jobs` (empty for a new run), with the piece of a killed
/// invocation, if its [`RUNNING_FILE`] is there, appended as [`KILLED`] and written back (the
/// caller holds the directory's lock).
pub fn recorded(jobs: &Path) -> Result<Vec<RunPiece>, IoError> {
    let path = jobs.join(PIECES_FILE);
    let mut pieces: Vec<RunPiece> = if path.exists() {
        granpack_io::read_json(&path)?
    } else {
        Vec::new()
    };
    let running = jobs.join(RUNNING_FILE);
    if running.exists() {
        let mut killed: RunPiece = granpack_io::read_json(&running)?;
        killed.outcome = KILLED.to_string();
        pieces.push(killed);
        granpack_io::write_json(&path, &pieces)?;
        std::fs::remove_file(&running).map_err(|error| IoError::Os {
            path: running.clone(),
            error,
        })?;
    }
    Ok(pieces)
}

/// The running piece of this invocation: what a killed run leaves behind.
pub struct Running {
    path: PathBuf,
    start: Instant,
    threads: usize,
    commit: String,
    /// Serialises the rewrites (the heartbeat thread and the jobs' stage events).
    written: Mutex<()>,
}

impl Running {
    /// Start the piece (writes [`RUNNING_FILE`] at once).
    pub fn start(jobs: &Path, threads: usize, commit: &str) -> Result<Self, IoError> {
        let r = Self {
            path: jobs.join(RUNNING_FILE),
            start: Instant::now(),
            threads,
            commit: commit.to_string(),
            written: Mutex::new(()),
        };
        r.beat()?;
        Ok(r)
    }

    /// Wall seconds since the piece started.
    pub fn seconds(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The piece as it stands, with `outcome`.
    pub fn piece(&self, outcome: &str) -> RunPiece {
        RunPiece {
            wall_seconds: self.seconds(),
            outcome: outcome.to_string(),
            threads: self.threads,
            commit: Some(self.commit.clone()),
            cpu_seconds: granpack_core::cpu::process_cpu_seconds(),
            load_average: granpack_core::cpu::load_average_1min(),
        }
    }

    /// Run `f` while a thread rewrites [`RUNNING_FILE`] every [`HEARTBEAT`].
    pub fn beating<T>(&self, f: impl FnOnce() -> T) -> T {
        std::thread::scope(|s| {
            let (done, ticks) = std::sync::mpsc::channel::<()>();
            s.spawn(move || {
                while let Err(RecvTimeoutError::Timeout) = ticks.recv_timeout(HEARTBEAT) {
                    // A heartbeat that cannot be written loses at most a killed piece's time;
                    // the run goes on, and its end reports a full disk when it writes its piece.
                    let _ = self.beat();
                }
            });
            let r = f();
            drop(done);
            r
        })
    }

    /// Rewrite [`RUNNING_FILE`] if `jp` finishes a stage (an assembly or a cycle state).
    pub fn on_event(&self, jp: &JobProgress) {
        if matches!(
            jp.event,
            JobEvent::Assembled { .. } | JobEvent::State { .. }
        ) {
            let _ = self.beat();
        }
    }

    /// Rewrite [`RUNNING_FILE`] with the piece so far.
    pub fn beat(&self) -> Result<(), IoError> {
        let _one = self.written.lock().unwrap_or_else(|p| p.into_inner());
        granpack_io::write_json(&self.path, &self.piece("running"))
    }

    /// End the piece: append it to `pieces` with `outcome`, write [`PIECES_FILE`] and remove
    /// [`RUNNING_FILE`] (in that order, so that a kill between the two counts the piece twice
    /// rather than not at all).
    pub fn finish(&self, pieces: &mut Vec<RunPiece>, outcome: &str) -> Result<RunPiece, IoError> {
        let _one = self.written.lock().unwrap_or_else(|p| p.into_inner());
        let piece = self.piece(outcome);
        pieces.push(piece.clone());
        let dir = self.path.parent().unwrap_or(Path::new("."));
        granpack_io::write_json(&dir.join(PIECES_FILE), pieces)?;
        self.remove()?;
        Ok(piece)
    }

    /// End the piece without recording it (the invocation did nothing in the directory: it was
    /// refused as another run's).
    pub fn discard(&self) -> Result<(), IoError> {
        let _one = self.written.lock().unwrap_or_else(|p| p.into_inner());
        self.remove()
    }

    fn remove(&self) -> Result<(), IoError> {
        match std::fs::remove_file(&self.path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(IoError::Os {
                path: self.path.clone(),
                error: e,
            }),
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_killed_pieces_running_file_is_appended_once_as_killed() {
        let d = tempfile::tempdir().unwrap();
        let first = Running::start(d.path(), 2, "abc").unwrap();
        let mut pieces = recorded(d.path()).unwrap(); // as the next invocation would see it
        assert_eq!(pieces.len(), 1);
        assert_eq!(pieces[0].outcome, KILLED);
        assert_eq!(pieces[0].threads, 2);
        assert!(!d.path().join(RUNNING_FILE).exists());
        drop(first);
        // The second invocation ends normally; a third finds both, and no running file.
        let second = Running::start(d.path(), 1, "def").unwrap();
        assert!(d.path().join(RUNNING_FILE).exists());
        let p = second.finish(&mut pieces, "complete").unwrap();
        assert!(p.wall_seconds >= 0.0);
        let again = recorded(d.path()).unwrap();
        assert_eq!(
            again.iter().map(|p| p.outcome.as_str()).collect::<Vec<_>>(),
            [KILLED, "complete"]
        );
        assert_eq!(again[1].commit.as_deref(), Some("def"));
    }
}
