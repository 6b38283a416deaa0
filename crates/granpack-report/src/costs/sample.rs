//! The stage-by-stage cost of one sample per protocol (`cargo xtask cost-table`): the metered
//! stages of each job as `granpack_studies::cost` records them ([`Job`], [`Row`], [`Kind`]),
//! and the markdown report ([`report`]) of `cost.md`.

use super::us_per_grain_step;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Kind of a metered stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Work before the first MD stage of a chain (gas growth, C's dilation and mixing).
    Setup,
    /// An assembly MD stage.
    Assembly,
    /// A cycle state on the loading branch (state 0 included).
    Loading,
    /// A cycle state on the unloading branch.
    Unloading,
    /// Record and moduli of a cycle state.
    Moduli,
}

/// One metered stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// What ran.
    pub label: String,
    /// Its kind.
    pub kind: Kind,
    /// MD steps.
    pub steps: u64,
    /// CPU seconds of the job's thread.
    pub cpu: f64,
    /// Steps until |P − P_target| ≤ 1 % P_target first held (cycle states), at the
    /// resolution of the equilibrium checks.
    pub travel_steps: Option<u64>,
}

/// The metered stages of one protocol's sample (`cost.json` is a list of them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Variant label.
    pub variant: String,
    /// Protocol.
    pub protocol: String,
    /// N.
    pub grains: usize,
    /// Stages in order.
    pub rows: Vec<Row>,
    /// Wall seconds of the job.
    pub wall: f64,
}

/// What a cost-table run was and how the machine was while it ran: the header of `cost.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Grains N per sample.
    pub grains: usize,
    /// Seed of the samples.
    pub seed: u64,
    /// The protocols as asked for (`A`, `B`, …).
    pub protocols: Vec<String>,
    /// Highest pressure of the cycle (Pa).
    pub p_max: f64,
    /// The rate-control variants as asked for (`fixed`, `prop:BAND:FAR`).
    pub variants: Vec<String>,
    /// Worker threads.
    pub threads: usize,
    /// Wall seconds of the whole run.
    pub wall: f64,
    /// Load average at the start.
    pub load_before: String,
    /// Load average at the end.
    pub load_after: String,
}

impl RunInfo {
    /// The header line of `cost.md`: the command that reproduces the run, the threads, the
    /// wall time and the load.
    pub fn header(&self) -> String {
        format!(
            "`cargo xtask cost-table --grains {} --seed {} --protocols {} --p-max {:e} --variants {}`, \
             {} worker threads, {:.0} s wall; load average {} at the start, {} at the end.",
            self.grains,
            self.seed,
            self.protocols.join(","),
            self.p_max,
            self.variants.join(","),
            self.threads,
            self.wall,
            self.load_before,
            self.load_after
        )
    }
}

fn us_cell(cpu: f64, steps: u64, n: usize) -> String {
    us_per_grain_step(cpu, steps, n).map_or("—".into(), |u| format!("{u:.2}"))
}

/// The markdown report: `header`, then a summary by kind, then per job the stage table.
pub fn report(header: &str, jobs: &[Job]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{header}\n");
    let _ = writeln!(
        s,
        "### Summary by stage kind (CPU s of the job's thread; share of the job's total)\n"
    );
    let _ = writeln!(
        s,
        "| protocol | variant | N | setup | assembly MD | loading MD | unloading MD | moduli + records | total CPU s | total steps | µs/grain-step (MD) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for j in jobs {
        let total: f64 = j.rows.iter().map(|r| r.cpu).sum();
        let steps: u64 = j.rows.iter().map(|r| r.steps).sum();
        let md: f64 = j.rows.iter().filter(|r| r.steps > 0).map(|r| r.cpu).sum();
        let cell = |k: Kind| {
            let (c, st): (f64, u64) = j
                .rows
                .iter()
                .filter(|r| r.kind == k)
                .fold((0.0, 0), |(c, st), r| (c + r.cpu, st + r.steps));
            if st > 0 {
                format!("{c:.1} ({:.0} %; {st} steps)", 100.0 * c / total)
            } else {
                format!("{c:.1} ({:.0} %)", 100.0 * c / total)
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {total:.1} | {steps} | {} |",
            j.protocol,
            j.variant,
            j.grains,
            cell(Kind::Setup),
            cell(Kind::Assembly),
            cell(Kind::Loading),
            cell(Kind::Unloading),
            cell(Kind::Moduli),
            us_cell(md, steps, j.grains)
        );
    }
    for j in jobs {
        let total: f64 = j.rows.iter().map(|r| r.cpu).sum();
        let _ = writeln!(
            s,
            "\n### {} ({}), N = {}: {total:.1} CPU s, {:.0} s wall\n",
            j.protocol, j.variant, j.grains, j.wall
        );
        let _ = writeln!(
            s,
            "| stage | kind | steps | travel steps (to 1 % of P) | CPU s | µs/grain-step | share |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for r in &j.rows {
            let _ = writeln!(
                s,
                "| {} | {:?} | {} | {} | {:.2} | {} | {:.1} % |",
                r.label,
                r.kind,
                r.steps,
                r.travel_steps.map_or("—".into(), |t| t.to_string()),
                r.cpu,
                us_cell(r.cpu, r.steps, j.grains),
                100.0 * r.cpu / total
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(label: &str, kind: Kind, steps: u64, cpu: f64, travel: Option<u64>) -> Row {
        Row {
            label: label.into(),
            kind,
            steps,
            cpu,
            travel_steps: travel,
        }
    }

    /// A job of 100 grains: 1 s setup, 4 s of assembly over 10 000 steps, 3 s loading over
    /// 5000 steps (travel 2000), 1 s unloading over 1000 steps, 1 s of moduli: 10 s in all.
    fn job() -> Job {
        Job {
            variant: "fixed".into(),
            protocol: "A".into(),
            grains: 100,
            rows: vec![
                row("gas", Kind::Setup, 0, 1.0, None),
                row("A: compress", Kind::Assembly, 10_000, 4.0, None),
                row("A: state 1", Kind::Loading, 5000, 3.0, Some(2000)),
                row("moduli + record, state 1", Kind::Moduli, 0, 1.0, None),
                row("A: state 2", Kind::Unloading, 1000, 1.0, None),
            ],
            wall: 12.0,
        }
    }

    #[test]
    fn the_summary_splits_the_cpu_time_by_kind_with_shares_and_cost_per_grain_step() {
        let md = report("HEADER", &[job()]);
        assert!(md.starts_with("HEADER\n\n"), "{md}");
        let summary = md.lines().find(|l| l.starts_with("| A | fixed |")).unwrap();
        // 8 s of MD over 16 000 steps of 100 grains: 5 µs per grain-step.
        assert_eq!(
            summary,
            "| A | fixed | 100 | 1.0 (10 %) | 4.0 (40 %; 10000 steps) | 3.0 (30 %; 5000 steps) \
             | 1.0 (10 %; 1000 steps) | 1.0 (10 %) | 10.0 | 16000 | 5.00 |"
        );
        assert!(
            md.contains("\n### A (fixed), N = 100: 10.0 CPU s, 12 s wall\n"),
            "{md}"
        );
        assert!(
            md.contains("| A: state 1 | Loading | 5000 | 2000 | 3.00 | 6.00 | 30.0 % |"),
            "{md}"
        );
        assert!(
            md.contains("| gas | Setup | 0 | — | 1.00 | — | 10.0 % |"),
            "{md}"
        );
    }

    #[test]
    fn the_header_is_the_command_that_reproduces_the_run() {
        let info = RunInfo {
            grains: 500,
            seed: 2,
            protocols: vec!["A".into(), "C".into()],
            p_max: 1e8,
            variants: vec!["fixed".into(), "prop:0.1:1e-3".into()],
            threads: 2,
            wall: 61.4,
            load_before: "1.00".into(),
            load_after: "2.00".into(),
        };
        assert_eq!(
            info.header(),
            "`cargo xtask cost-table --grains 500 --seed 2 --protocols A,C --p-max 1e8 --variants \
             fixed,prop:0.1:1e-3`, 2 worker threads, 61 s wall; load average 1.00 at the start, \
             2.00 at the end."
        );
    }

    #[test]
    fn jobs_read_back_what_was_written() {
        let text = serde_json::to_string_pretty(&[job()]).unwrap();
        let back: Vec<Job> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, [job()]);
        assert!(text.contains("\"kind\": \"assembly\""), "{text}");
    }
}
