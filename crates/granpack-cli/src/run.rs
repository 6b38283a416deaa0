//! `granpack run SCENE.toml`: a scene file with flags on top (built-in defaults < file <
//! flags), run by `granpack_scene::driver` (the same driver as `cargo xtask paper-figures`).
//! A bad file or flag exits with status 2 naming the line, the field and the allowed values,
//! before the output directory is created.

use granpack_md::RateCap;
use granpack_protocol::Protocol;
use granpack_scene::driver::{self, Outcome, Progress, RunOptions, Stop};
use granpack_scene::{Overrides, Scene};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `granpack run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML; `granpack config --defaults` prints a commented template).
    scene: PathBuf,
    /// Output directory (scene: `outputs.directory`). Rerunning into it resumes the run.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (scene: `threads`).
    #[arg(long)]
    threads: Option<usize>,
    /// Samples per protocol (scene: `samples`).
    #[arg(long)]
    samples: Option<usize>,
    /// Grains N per sample (scene: `grains`).
    #[arg(long)]
    grains: Option<usize>,
    /// Seed of sample 0 (scene: `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Protocols, comma-separated (scene: `protocols`).
    #[arg(long, value_delimiter = ',')]
    protocols: Option<Vec<Protocol>>,
    /// Highest pressure of the cycle, Pa (scene: `cycle.p_max`).
    #[arg(long)]
    p_max: Option<f64>,
    /// Rate control, `fixed` or `proportional:BAND:FAR` (scene: `cycle.rate_cap`).
    #[arg(long, value_parser = granpack_scene::parse_rate_cap)]
    rate_cap: Option<RateCap>,
}

impl RunArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            out: self.out.clone(),
            threads: self.threads,
            samples: self.samples,
            grains: self.grains,
            seed: self.seed,
            protocols: self.protocols.clone(),
            p_max: self.p_max,
            rate_cap: self.rate_cap,
        }
    }
}

/// Run (or resume) a scene; the exit status of the driver's outcome.
pub fn run(a: &RunArgs) -> ExitCode {
    let scene = Scene::from_path(&a.scene)
        .map_err(|e| e.to_string())
        .and_then(|s| {
            s.with(&a.overrides())
                .map_err(|e| format!("command line: {e}"))
        });
    let scene = match scene {
        Ok(s) => s,
        Err(e) => {
            eprintln!("granpack: error: {e}");
            return ExitCode::from(2);
        }
    };
    let args: Vec<String> = std::env::args().collect();
    let command = args.join(" ");
    let resume = format!("granpack {}", args[1..].join(" "));
    let opts = RunOptions {
        name: "granpack",
        command: &command,
        resume: &resume,
        stop: Stop::Signals,
        progress: Progress::Display,
    };
    match driver::run(&scene, &opts) {
        Ok(Outcome::Complete { written, .. }) => {
            for w in written {
                println!("wrote {}", w.display());
            }
            ExitCode::SUCCESS
        }
        Ok(o) => ExitCode::from(o.exit_code()),
        Err(e) => {
            eprintln!("granpack: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
