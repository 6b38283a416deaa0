//! granpack's task runner: `cargo xtask <task>`. A thin layer of commands: the simulations come
//! from the granpack crates, the analysis and the charts from `granpack-report`.

mod cost;
mod fuzz;
mod paper;
mod peers;
mod protocol_d;
mod scale;
mod speed_accuracy;
mod stability;
mod stage_costs;

use clap::{Parser, Subcommand};

/// granpack's task runner (`cargo xtask <task> --help` for a task's options).
#[derive(Debug, Parser)]
#[command(name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

/// The tasks.
#[derive(Debug, Subcommand)]
enum Task {
    /// Reproduce the paper: protocols A-D, the pressure cycle, Table 1, Figures 1-3, REPORT.md.
    PaperFigures(paper::Args),
    /// Cost against error for each numerical knob, and what modelling less saves.
    SpeedAccuracy(speed_accuracy::Args),
    /// Where the CPU time of one sample goes, stage by stage (steps, CPU s, µs per grain-step).
    CostTable(cost::Args),
    /// Where the time of an ensemble run went, from its jobs' stage logs (finished or not).
    StageCosts(stage_costs::Args),
    /// Where each method breaks, with the guards that refuse it.
    Stability(stability::Args),
    /// granpack against LAMMPS on the same state.
    BenchPeers(peers::Args),
    /// What moves protocol D's density: assembly cap, damping, gas velocities.
    ProtocolD(protocol_d::Args),
    /// Throw random and mutated files at every reader: no panic, hang or unbounded allocation.
    Fuzz(fuzz::Args),
    /// The MD step from 10³ to 10⁶ grains: cost per grain-step, threads, memory, checkpoint.
    Scale(scale::Args),
    /// One restart cycle of a checkpoint, for `scale` to measure its memory in a fresh process.
    #[command(hide = true)]
    ScaleCycle(scale::CycleArgs),
}

fn main() -> std::process::ExitCode {
    let done = match Cli::parse().task {
        Task::PaperFigures(a) => paper::main(a),
        Task::SpeedAccuracy(a) => speed_accuracy::main(a),
        Task::CostTable(a) => cost::main(a),
        Task::StageCosts(a) => stage_costs::main(a),
        Task::Stability(a) => stability::main(a),
        Task::BenchPeers(a) => peers::main(a),
        Task::ProtocolD(a) => protocol_d::main(a),
        Task::Fuzz(a) => fuzz::main(a),
        Task::Scale(a) => scale::main(a),
        Task::ScaleCycle(a) => scale::cycle(a),
    };
    match done {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", granpack_core::error_chain(&*e));
            // Bad input exits with status 2, as clap's own refusals and the granpack binary do.
            std::process::ExitCode::from(if bad_input(&e) { 2 } else { 1 })
        }
    }
}

/// Whether `e` refuses the input (a flag or plan value out of range) rather than reporting a
/// failure of the run.
fn bad_input(e: &anyhow::Error) -> bool {
    use granpack_studies::{cost, peers, protocol_d, scale, speed_accuracy, stability};
    e.chain().any(|c| {
        c.is::<granpack_core::ParamError>()
            || matches!(
                c.downcast_ref(),
                Some(speed_accuracy::RunError::Plan { .. })
            )
            || matches!(c.downcast_ref(), Some(cost::CostError::Variant { .. }))
            || matches!(c.downcast_ref(), Some(peers::PeersError::Plan { .. }))
            || matches!(
                c.downcast_ref(),
                Some(
                    protocol_d::ProtocolDError::Plan { .. }
                        | protocol_d::ProtocolDError::UnknownSetting(_)
                )
            )
            || matches!(
                c.downcast_ref(),
                Some(scale::ScaleError::Plan { .. } | scale::ScaleError::Size { .. })
            )
            || matches!(
                c.downcast_ref(),
                Some(stability::StabilityError::Plan { .. })
            )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn plan_refusals_are_bad_input_and_run_failures_are_not() {
        let plan = granpack_studies::speed_accuracy::RunError::Plan {
            field: "seeds",
            value: "1".into(),
            allowed: "at least 2",
        };
        assert!(bad_input(&anyhow::Error::new(plan)));
        let param = granpack_core::ParamError::new("grains", 3, ">= 4");
        assert!(bad_input(
            &anyhow::Error::new(param).context("speed-accuracy")
        ));
        let io = std::io::Error::other("disk full");
        assert!(!bad_input(&anyhow::Error::new(io)));
    }

    #[test]
    fn command_line_is_consistent_and_names_every_task() {
        Cli::command().debug_assert();
        let (hidden, shown): (Vec<_>, Vec<_>) = Cli::command()
            .get_subcommands()
            .cloned()
            .partition(|c| c.is_hide_set());
        let names: Vec<String> = shown.iter().map(|c| c.get_name().to_string()).collect();
        let hidden: Vec<String> = hidden.iter().map(|c| c.get_name().to_string()).collect();
        // The one internal task: `scale`'s restart cycle in a child process.
        assert_eq!(hidden, ["scale-cycle"]);
        assert_eq!(
            names,
            [
                "paper-figures",
                "speed-accuracy",
                "cost-table",
                "stage-costs",
                "stability",
                "bench-peers",
                "protocol-d",
                "fuzz",
                "scale"
            ]
        );
        let e = Cli::try_parse_from(["cargo xtask", "no-such-task"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::InvalidSubcommand);
        let Task::PaperFigures(a) =
            Cli::try_parse_from(["cargo xtask", "paper-figures", "--samples", "2"])
                .unwrap()
                .task
        else {
            panic!("paper-figures parses as the paper task")
        };
        assert_eq!(a.samples, Some(2));
    }
}
