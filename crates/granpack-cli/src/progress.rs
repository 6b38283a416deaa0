//! Progress display: a refreshing line on a terminal, plain log lines when piped.

use granpack_protocol::Progress as Info;
use std::io::{IsTerminal, Write};
use std::time::Instant;

/// Progress reporter for long runs.
pub struct Progress {
    tty: bool,
    start: Instant,
    last: f64,
    last_steps: u64,
    last_stage: String,
}

impl Progress {
    /// A reporter on standard error.
    pub fn new() -> Self {
        Self {
            tty: std::io::stderr().is_terminal(),
            start: Instant::now(),
            last: -1e9,
            last_steps: 0,
            last_stage: String::new(),
        }
    }

    /// Show one update (throttled).
    pub fn update(&mut self, p: &Info) {
        let now = self.start.elapsed().as_secs_f64();
        let new_stage = p.stage != self.last_stage;
        let interval = if self.tty { 0.25 } else { 10.0 };
        if !new_stage && now - self.last < interval {
            return;
        }
        let rate = if new_stage || now <= self.last {
            0.0
        } else {
            (p.steps.saturating_sub(self.last_steps)) as f64 / (now - self.last)
        };
        let r = &p.residuals;
        let line = format!(
            "[{:7.1}s] {} | P={:.3e}/{:.1e} Pa phi={:.4} | steps={} ({:.0}/s) | res F={:.1e} T={:.1e} S={:.1e} K={:.1e} Krot={:.1e}",
            now,
            p.stage,
            p.pressure,
            p.target,
            p.packing_fraction,
            p.steps,
            rate,
            r.force,
            r.torque,
            r.stress,
            r.kinetic,
            r.rotational_kinetic
        );
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{line}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
        self.last = now;
        self.last_steps = p.steps;
        self.last_stage = p.stage.to_string();
    }

    /// End the display (newline on a terminal).
    pub fn finish(&mut self) {
        if self.tty {
            eprintln!();
        }
    }
}
