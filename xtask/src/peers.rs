//! `cargo xtask bench-peers`: granpack against LAMMPS on the same jammed periodic state. The
//! runs (and the description of the comparison) are `granpack_studies::peers`, the tables
//! `granpack_report::peers`.

use anyhow::Result;
use clap::Parser;
use granpack_report::peers::{self as report, Header, Settings};
use granpack_studies::peers::{self, PeersError, PeersPlan};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "bench-peers",
    about = "granpack against LAMMPS on the same jammed state"
)]
pub struct Args {
    /// Grain counts.
    #[arg(long, value_delimiter = ',', default_value = "4000,32000")]
    grains: Vec<usize>,
    /// Pressures (Pa).
    #[arg(long, value_delimiter = ',', default_value = "1e4,1e6")]
    pressures: Vec<f64>,
    /// Seed of the jammed states.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Use these checkpoints instead of the jammed builder (overrides --grains/--pressures).
    #[arg(long, value_delimiter = ',')]
    from: Vec<PathBuf>,
    /// MD steps of each run, in each code.
    #[arg(long, default_value_t = 300)]
    steps: u64,
    /// Timed runs per code (from the same start; the table shows the fastest and the median).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Threads of the parallel granpack run.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Steps of the LAMMPS run that rebuilds its neighbour list every step.
    #[arg(long, default_value_t = 50)]
    rebuild_steps: u64,
    /// Interleaved rounds of the rebuild timing (granpack builds, then one LAMMPS rebuild run).
    #[arg(long, default_value_t = 3)]
    rebuild_rounds: usize,
    /// States of more grains are built as k×k×k periodic copies of a state of N/k³ grains when
    /// N/k³ equals this (`JammedParams::tiles`; 0: always build directly).
    #[arg(long, default_value_t = 4000)]
    tile_base: usize,
    /// Directory of the cached jammed states.
    #[arg(long, default_value = "target/bench-states")]
    states: PathBuf,
    /// Only build (or load) the states and print how they were made.
    #[arg(long)]
    build_only: bool,
    /// Only the agreement on the moving, sliding state (no speed or rebuild timing, no
    /// agreement at rest); the report then holds the states and that table.
    #[arg(long)]
    agreement_only: bool,
    /// Working directory for the exported states and LAMMPS runs.
    #[arg(long, default_value = "target/bench-peers")]
    work: PathBuf,
    /// Markdown report.
    #[arg(long, default_value = "docs/bench-peers.md")]
    out: PathBuf,
}

impl Args {
    fn plan(&self) -> PeersPlan {
        PeersPlan {
            grains: self.grains.clone(),
            pressures: self.pressures.clone(),
            seed: self.seed,
            from: self.from.clone(),
            steps: self.steps,
            repeats: self.repeats,
            threads: self.threads,
            rebuild_steps: self.rebuild_steps,
            rebuild_rounds: self.rebuild_rounds,
            tile_base: self.tile_base,
            states: self.states.clone(),
            work: self.work.clone(),
        }
    }
}

/// Run the task.
pub fn main(args: Args) -> Result<()> {
    let plan = args.plan();
    let lmp = peers::find_lmp();
    if lmp.is_none() && !args.build_only {
        return Err(PeersError::NoLammps.into());
    }
    plan.validate()?;
    let load_before = granpack_core::cpu::load_average_text();
    let states = peers::load_states(&plan)?;
    let state_rows: Vec<_> = states.iter().map(|s| s.row()).collect();
    if args.build_only {
        let mut md = String::new();
        report::build_table(&mut md, &state_rows);
        print!("{md}");
        return Ok(());
    }
    let lmp = lmp.expect("checked above");
    let mut rows = Vec::new();
    let mut moving_rows = Vec::new();
    for s in &states {
        eprintln!("bench-peers: moving, sliding state {}", s.label);
        for r in peers::compare_moving(&lmp, &s.sim, &s.label, &plan.work, plan.steps)? {
            println!("{}", report::moving_summary_line(&r));
            moving_rows.push(r);
        }
        if args.agreement_only {
            continue;
        }
        eprintln!("bench-peers: comparing {}", s.label);
        let r = peers::compare(&lmp, &s.sim, &s.label, &plan)?;
        println!("{}", report::summary_line(&r, plan.threads));
        rows.push(r);
    }
    let header = Header {
        command_args: std::env::args().skip(2).map(|a| format!(" {a}")).collect(),
        machine: granpack_core::cpu::machine(),
        load_before,
        load_after: granpack_core::cpu::load_average_text(),
        lammps: lmp.display().to_string(),
        lammps_version: peers::lammps_version(&lmp),
    };
    let settings = Settings {
        threads: plan.threads,
        repeats: plan.repeats,
        rebuild_rounds: plan.rebuild_rounds,
        rebuild_steps: plan.rebuild_steps,
        agreement_only: args.agreement_only,
    };
    let md = report::render(&header, &settings, &state_rows, &rows, &moving_rows);
    if let Some(dir) = args.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    granpack_io::write_atomic(&args.out, md.as_bytes())?;
    println!("wrote {}", args.out.display());
    report::check(&rows, &moving_rows, plan.threads).map_err(PeersError::Tolerance)?;
    Ok(())
}
