//! `cargo xtask cost-table`: where the CPU time of one sample goes, stage by stage.
//!
//! One sample of each asked protocol (seed `--seed`, N = `--grains`) runs the paper's pipeline
//! (gas, assembly stages, the full cycle with moduli on the ascending branch, as
//! `run_ensemble` does it: one thread per job, C made from A's assembled state in A's job) and
//! every stage is metered on the thread that ran it: MD steps, CPU seconds (Linux
//! `/proc/thread-self/schedstat`), µs per grain-step and share of the job's total. For each
//! cycle state the steps until the mean pressure first comes within 1 % of the target (the
//! *travel*, limited by the strain-rate cap) are split from the rest (the *approach* to
//! equilibrium). Several `--variants` of the cycle's rate control run side by side on the same
//! pool, so that their costs are compared in one run. Writes `cost.md` and `cost.json` in
//! `--out`.

use crate::speed_accuracy::thread_cpu_seconds;
use anyhow::{Context, Result, bail};
use clap::Parser;
use granpack_core::Rng;
use granpack_md::RateCap;
use granpack_protocol::{
    AssemblyParams, Branch, CycleParams, Progress, Protocol, RattlerRule, assemble, run_cycle,
    vibrate,
};
use rayon::prelude::*;
use serde::Serialize;
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Stage-by-stage cost of one sample per protocol.
#[derive(Debug, Parser)]

pub struct Args {
    /// Grains N per sample.
    #[arg(long, default_value_t = 1000)]
    pub grains: usize,
    /// Seed of the sample.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Protocols (comma-separated, of A, B, C, D; C runs in A's job from A's state).
    #[arg(long, value_delimiter = ',', default_value = "A,B,C,D")]
    pub protocols: Vec<String>,
    /// Highest pressure of the cycle (Pa).
    #[arg(long, default_value_t = 1e8)]
    pub p_max: f64,
    /// Rate-control variants of the cycle, comma-separated: `fixed` (the default) or
    /// `prop:BAND:FAR` ([`RateCap::Proportional`] with that band and far inertia).
    #[arg(long, value_delimiter = ',', default_value = "fixed")]
    pub variants: Vec<String>,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "cost-table")]
    pub out: PathBuf,
}

/// Kind of a metered stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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
#[derive(Debug, Clone, Serialize)]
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

/// The metered stages of one protocol's sample.
#[derive(Debug, Clone, Serialize)]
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

/// Splits a job's thread time into stages from the progress callbacks.
struct Meter {
    rows: Vec<Row>,
    /// CPU at the last event.
    last_cpu: f64,
    /// The open MD stage: (label, kind, CPU at its first check, steps, travel).
    open: Option<(String, Kind, f64, u64, Option<u64>)>,
    setup_label: String,
}

impl Meter {
    fn new(setup_label: &str) -> Self {
        Self {
            rows: Vec::new(),
            last_cpu: cpu(),
            open: None,
            setup_label: setup_label.into(),
        }
    }

    fn close(&mut self) {
        if let Some((label, kind, start, steps, travel)) = self.open.take() {
            self.rows.push(Row {
                label,
                kind,
                steps,
                cpu: self.last_cpu - start,
                travel_steps: travel,
            });
        }
    }

    fn progress(&mut self, p: &Progress, kind: Kind) {
        let now = cpu();
        if self.open.as_ref().is_none_or(|o| o.0 != p.stage) {
            self.close();
            if self.rows.is_empty() || now - self.last_cpu > 1e-3 {
                let label = std::mem::replace(&mut self.setup_label, "between stages".into());
                self.rows.push(Row {
                    label,
                    kind: Kind::Setup,
                    steps: 0,
                    cpu: now - self.last_cpu,
                    travel_steps: None,
                });
            }
            self.open = Some((p.stage.to_string(), kind, now, 0, None));
        }
        let o = self.open.as_mut().expect("opened above");
        o.3 = p.steps;
        if o.4.is_none() && (p.pressure - p.target).abs() <= 1e-2 * p.target {
            o.4 = Some(p.steps);
        }
        self.last_cpu = now;
    }

    /// A cycle state was recorded (after its moduli).
    fn state_done(&mut self, label: String) {
        self.close();
        let now = cpu();
        self.rows.push(Row {
            label,
            kind: Kind::Moduli,
            steps: 0,
            cpu: now - self.last_cpu,
            travel_steps: None,
        });
        self.last_cpu = now;
    }
}

fn cpu() -> f64 {
    thread_cpu_seconds().unwrap_or(f64::NAN)
}

fn parse_variant(v: &str) -> Result<RateCap> {
    if v == "fixed" {
        return Ok(RateCap::Fixed);
    }
    let parts: Vec<&str> = v.split(':').collect();
    match parts.as_slice() {
        ["prop", band, far] => {
            let r = RateCap::Proportional {
                band: band.parse().context("variant band")?,
                far_inertia: far.parse().context("variant far inertia")?,
            };
            r.validate()?;
            Ok(r)
        }
        _ => bail!("variant `{v}`: expected `fixed` or `prop:BAND:FAR`"),
    }
}

fn parse_protocol(p: &str) -> Result<Protocol> {
    Ok(match p {
        "A" => Protocol::A,
        "B" => Protocol::B,
        "C" => Protocol::C,
        "D" => Protocol::D,
        _ => bail!("protocol `{p}`: expected one of A, B, C, D"),
    })
}

/// Run one chain (A [+ C], B or D) with one variant; returns one job per protocol.
fn run_chain(
    chain: &[Protocol],
    variant: &str,
    rate_cap: RateCap,
    ap: &AssemblyParams,
    cp: &CycleParams,
) -> Result<Vec<Job>> {
    let start = Instant::now();
    let base = if chain[0] == Protocol::C {
        Protocol::A
    } else {
        chain[0]
    };
    let meter = RefCell::new(Meter::new("gas (event-driven growth) + setup"));
    let mut progress = |p: &Progress| meter.borrow_mut().progress(p, Kind::Assembly);
    let a = assemble(base, ap, &mut progress)?;
    meter.borrow_mut().close();
    let cp = CycleParams {
        rate_cap,
        ..cp.clone()
    };
    let mut out = Vec::new();
    let cycle = |mut sim: granpack_md::Simulation, protocol: Protocol, rule: RattlerRule| {
        let kind = RefCell::new(Kind::Loading);
        let mut progress = |p: &Progress| meter.borrow_mut().progress(p, *kind.borrow());
        let schedule = cp.schedule();
        let mut on_state = |_: &granpack_md::Simulation, r: &granpack_protocol::CycleRecord| {
            let label = format!("moduli + record, state {}", r.index);
            meter.borrow_mut().state_done(label);
            if let Some(&(_, b)) = schedule.get(r.index + 1) {
                *kind.borrow_mut() = match b {
                    Branch::Ascending => Kind::Loading,
                    Branch::Descending => Kind::Unloading,
                };
            }
            Ok(())
        };
        run_cycle(
            &mut sim,
            protocol,
            ap,
            rule,
            &cp,
            0,
            &mut progress,
            &mut on_state,
        )
    };
    let job = |protocol: Protocol, rows: Vec<Row>, wall: f64| Job {
        variant: variant.into(),
        protocol: protocol.to_string(),
        grains: ap.grains,
        rows,
        wall,
    };
    if chain.contains(&base) {
        cycle(a.sim.clone(), base, a.rattler_rule)?;
        let rows = std::mem::take(&mut meter.borrow_mut().rows);
        out.push(job(base, rows, start.elapsed().as_secs_f64()));
    }
    if chain.contains(&Protocol::C) {
        let start_c = Instant::now();
        {
            let mut m = meter.borrow_mut();
            m.rows.clear();
            m.setup_label = "dilate + event-driven mixing".into();
            m.last_cpu = cpu();
        }
        let mut rng = Rng::stream(ap.seed, Protocol::C as u64);
        let mut progress = |p: &Progress| meter.borrow_mut().progress(p, Kind::Assembly);
        let c = vibrate(&a.sim, ap, &mut rng, &mut progress)?;
        meter.borrow_mut().close();
        cycle(c.sim, Protocol::C, c.rattler_rule)?;
        let rows = std::mem::take(&mut meter.borrow_mut().rows);
        out.push(job(Protocol::C, rows, start_c.elapsed().as_secs_f64()));
    }
    Ok(out)
}

/// Entry point.
pub fn main(args: Args) -> Result<()> {
    let protocols: Vec<Protocol> = args
        .protocols
        .iter()
        .map(|p| parse_protocol(p))
        .collect::<Result<_>>()?;
    let variants: Vec<(String, RateCap)> = args
        .variants
        .iter()
        .map(|v| Ok((v.clone(), parse_variant(v)?)))
        .collect::<Result<_>>()?;
    let mut ap = AssemblyParams {
        grains: args.grains,
        seed: args.seed,
        ..AssemblyParams::default()
    };
    ap.md.parallel_threshold = usize::MAX;
    ap.validate()?;
    let cp = CycleParams {
        p_max: args.p_max,
        ..CycleParams::default()
    };
    cp.validate()?;
    let want = |p: Protocol| protocols.contains(&p);
    let mut chains: Vec<Vec<Protocol>> = Vec::new();
    if want(Protocol::A) || want(Protocol::C) {
        chains.push(
            [Protocol::A, Protocol::C]
                .into_iter()
                .filter(|p| want(*p))
                .collect(),
        );
    }
    for p in [Protocol::B, Protocol::D] {
        if want(p) {
            chains.push(vec![p]);
        }
    }
    let tasks: Vec<(&Vec<Protocol>, &(String, RateCap))> = variants
        .iter()
        .flat_map(|v| chains.iter().map(move |c| (c, v)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()?;
    let load0 = granpack_core::cpu::load_average_text();
    let t0 = Instant::now();
    let results: Vec<Result<Vec<Job>>> = pool.install(|| {
        tasks
            .par_iter()
            .map(|(chain, (name, rc))| {
                let r = run_chain(chain, name, *rc, &ap, &cp)
                    .with_context(|| format!("{name}, chain {chain:?}"));
                if let Ok(jobs) = &r {
                    for j in jobs {
                        eprintln!(
                            "cost-table: {} {} done in {:.0} s",
                            j.variant, j.protocol, j.wall
                        );
                    }
                }
                r
            })
            .collect()
    });
    let mut jobs = Vec::new();
    for r in results {
        jobs.extend(r?);
    }
    jobs.sort_by(|a, b| (&a.protocol, &a.variant).cmp(&(&b.protocol, &b.variant)));
    let wall = t0.elapsed().as_secs_f64();
    let header = format!(
        "`cargo xtask cost-table --grains {} --seed {} --protocols {} --p-max {:e} --variants {}`, \
         {} worker threads, {wall:.0} s wall; load average {} at the start, {} at the end.",
        args.grains,
        args.seed,
        args.protocols.join(","),
        args.p_max,
        args.variants.join(","),
        pool.current_num_threads(),
        load0,
        granpack_core::cpu::load_average_text()
    );
    let md = report(&header, &jobs);
    std::fs::create_dir_all(&args.out)?;
    write_atomic(&args.out.join("cost.md"), md.as_bytes())?;
    write_atomic(
        &args.out.join("cost.json"),
        serde_json::to_string_pretty(&jobs)?.as_bytes(),
    )?;
    print!("{md}");
    Ok(())
}

fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

fn us_per_grain_step(cpu: f64, steps: u64, n: usize) -> String {
    if steps == 0 {
        "—".into()
    } else {
        format!("{:.2}", cpu / (steps as f64 * n as f64) * 1e6)
    }
}

/// The markdown report: per job the stage table, then a summary by kind.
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
            us_per_grain_step(md, steps, j.grains)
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
                us_per_grain_step(r.cpu, r.steps, j.grains),
                100.0 * r.cpu / total
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_variant("fixed").unwrap(), RateCap::Fixed);
        assert_eq!(
            parse_variant("prop:0.05:1e-3").unwrap(),
            RateCap::Proportional {
                band: 0.05,
                far_inertia: 1e-3
            }
        );
        assert!(parse_variant("prop:0:1e-3").is_err());
        assert!(parse_variant("adaptive").is_err());
        assert!(parse_protocol("E").is_err());
    }

    /// A tiny A sample through a short cycle: every stage is metered once and the step counts
    /// add up to the protocol's own records.
    #[test]
    fn tiny_chain_meters_every_stage() {
        let ap = AssemblyParams {
            grains: 30,
            assembly_inertia: 3e-3,
            ..AssemblyParams::default()
        };
        // The direct run below uses `cp` as it is: its rate control is the chain's.
        let cp = CycleParams {
            p_max: 1e5,
            moduli: granpack_protocol::ModuliWhen::Never,
            rate_cap: RateCap::Fixed,
            ..CycleParams::default()
        };
        let jobs = run_chain(&[Protocol::A], "fixed", RateCap::Fixed, &ap, &cp).unwrap();
        assert_eq!(jobs.len(), 1);
        let rows = &jobs[0].rows;
        assert_eq!(rows[0].kind, Kind::Setup);
        let states = cp.schedule().len();
        let count = |k: Kind| rows.iter().filter(|r| r.kind == k).count();
        assert_eq!(count(Kind::Moduli), states);
        assert_eq!(count(Kind::Loading) + count(Kind::Unloading), states);
        assert_eq!(count(Kind::Unloading), states / 2);
        // Same sample, run directly: the cycle's step counts agree with the meter's.
        let mut a = assemble(Protocol::A, &ap, &mut |_| {}).unwrap();
        let recs = run_cycle(
            &mut a.sim,
            Protocol::A,
            &ap,
            a.rattler_rule,
            &cp,
            0,
            &mut |_| {},
            &mut |_, _| Ok(()),
        )
        .unwrap();
        let metered: Vec<u64> = rows
            .iter()
            .filter(|r| matches!(r.kind, Kind::Loading | Kind::Unloading))
            .map(|r| r.steps)
            .collect();
        let direct: Vec<u64> = recs.iter().map(|r| r.record.steps).collect();
        assert_eq!(metered, direct);
        assert!(rows.iter().all(|r| r.cpu >= 0.0 || r.cpu.is_nan()));
    }
}
