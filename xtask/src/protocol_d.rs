//! `cargo xtask protocol-d`: what moves protocol D's packing fraction and coordination.
//!
//! The paper says only "directly compressing the granular gas ... with μ = 0.3". This task
//! assembles D at N = 1000 (3 seeds) for settings the paper leaves open, one factor at a time
//! around the defaults: the inertia-number cap of the assembly (I_max from 10⁻⁴ to 10⁻¹, at
//! ζ = 0.98 and a gas at rest), the contact damping ζ during the compression (at I_max =
//! 10⁻³), and a gas that keeps its event-driven velocities at the temperature that balances P
//! (`GasVelocities::Thermal`), plus combined corners. It writes `runs.csv` (one line per run,
//! appended as runs finish; runs already in it are skipped, so an interrupted sweep resumes),
//! `table.md` (mean ± r.m.s. per setting) and `protocol-d.svg` under `--out`; the discussion
//! is `docs/protocol-d.md`.
//!
//! Each run is serial inside (`parallel_threshold = usize::MAX`); runs go in parallel on a
//! rayon pool. CPU seconds are the run's thread CPU time from `/proc/thread-self/schedstat`
//! (on-CPU nanoseconds), which a loaded machine does not inflate the way it inflates wall time.

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use granpack_protocol::{AssemblyParams, GasVelocities, Protocol, assemble};
use granpack_report::chart::palette;
use plotters::prelude::*;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Sweep protocol D's assembly settings.
#[derive(Debug, Parser)]

pub struct Args {
    /// Grains N per run.
    #[arg(long, default_value_t = 1000)]
    pub grains: usize,
    /// Seeds per setting (seeds `seed`, `seed + 1`, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (runs.csv, table.md, protocol-d.svg).
    #[arg(long, default_value = "docs/protocol-d")]
    pub out: PathBuf,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the settings with these labels (comma-separated; see --list).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Seeds for the settings with I_max = 10⁻⁴ (about ten times the cost of the others);
    /// default: --seeds.
    #[arg(long)]
    pub slow_seeds: Option<u64>,
    /// Print the grid and exit.
    #[arg(long)]
    pub list: bool,
    /// Do not simulate: rewrite table.md and the figure from runs.csv.
    #[arg(long)]
    pub report_only: bool,
}

/// One point of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Short unique label (the CSV key with the seed).
    pub label: String,
    /// Which sweep it belongs to (cap, zeta, gas, corner).
    pub group: &'static str,
    /// Inertia-number cap of the assembly.
    pub cap: f64,
    /// Contact damping ratio during the compression.
    pub zeta: f64,
    /// The gas's velocities.
    pub gas: GasVelocities,
}

const ZETA0: f64 = 0.98;
const CAP0: f64 = 1e-3;
const THERMAL: GasVelocities = GasVelocities::Thermal {
    pressure_ratio: 1.0,
};

fn setting(group: &'static str, cap: f64, zeta: f64, gas: GasVelocities) -> Setting {
    let g = match gas {
        GasVelocities::AtRest => "rest".to_string(),
        GasVelocities::Thermal { pressure_ratio } => format!("thermal{pressure_ratio}"),
    };
    Setting {
        label: format!("cap{cap:e}_zeta{zeta}_{g}"),
        group,
        cap,
        zeta,
        gas,
    }
}

/// The grid: one factor at a time around the defaults (I_max = 10⁻³, ζ = 0.98, at rest),
/// plus corners combining the factors that raise Φ.
pub fn grid() -> Vec<Setting> {
    let rest = GasVelocities::AtRest;
    let mut g = Vec::new();
    for cap in [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1] {
        g.push(setting("cap", cap, ZETA0, rest));
    }
    for zeta in [0.3, 0.05] {
        g.push(setting("zeta", CAP0, zeta, rest));
    }
    g.push(setting("gas", CAP0, ZETA0, THERMAL));
    g.push(setting("corner", CAP0, 0.05, THERMAL));
    g.push(setting("corner", 1e-1, 0.05, rest));
    g.push(setting("corner", 1e-1, 0.05, THERMAL));
    g
}

/// One finished run (a line of runs.csv).
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Setting label.
    pub label: String,
    /// Grains.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// Packing fraction Φ.
    pub phi: f64,
    /// Backbone coordination z*.
    pub z_star: f64,
    /// Rattler fraction f0.
    pub f0: f64,
    /// Total MD steps from the gas.
    pub steps: u64,
    /// Thread CPU seconds of the run.
    pub cpu_s: f64,
    /// Stop reason (`equilibrium`, or the error).
    pub stop: String,
}

const HEADER: &str = "label,grains,seed,cap,zeta,gas,phi,z_star,f0,steps,cpu_s,stop";

fn gas_name(g: GasVelocities) -> String {
    match g {
        GasVelocities::AtRest => "at_rest".into(),
        GasVelocities::Thermal { pressure_ratio } => format!("thermal(p_ratio={pressure_ratio})"),
    }
}

fn csv_line(r: &Run, s: &Setting) -> String {
    format!(
        "{},{},{},{:e},{},{},{:.6},{:.5},{:.5},{},{:.2},{}",
        r.label,
        r.grains,
        r.seed,
        s.cap,
        s.zeta,
        gas_name(s.gas),
        r.phi,
        r.z_star,
        r.f0,
        r.steps,
        r.cpu_s,
        r.stop.replace([',', '\n'], ";")
    )
}

/// Parse runs.csv (header, then one line per run); unknown lines are an error.
pub fn parse_csv(text: &str) -> Result<Vec<Run>> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        if k == 0 {
            if line != HEADER {
                bail!("runs.csv: unexpected header `{line}` (want `{HEADER}`)");
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 12 {
            bail!("runs.csv line {}: {} fields, want 12", k + 1, f.len());
        }
        let num = |i: usize| -> Result<f64> {
            f[i].parse::<f64>()
                .with_context(|| format!("runs.csv line {} field {}", k + 1, i + 1))
        };
        out.push(Run {
            label: f[0].to_string(),
            grains: f[1].parse().context("grains")?,
            seed: f[2].parse().context("seed")?,
            phi: num(6)?,
            z_star: num(7)?,
            f0: num(8)?,
            steps: f[9].parse().context("steps")?,
            cpu_s: num(10)?,
            stop: f[11].to_string(),
        });
    }
    Ok(out)
}

/// On-CPU nanoseconds of the calling thread (`/proc/thread-self/schedstat`), if available.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn run_one(s: &Setting, grains: usize, seed: u64) -> Run {
    let mut p = AssemblyParams {
        grains,
        seed,
        assembly_inertia: s.cap,
        gas_velocities: s.gas,
        assembly_damping_ratio: Some(s.zeta),
        ..AssemblyParams::default()
    };
    p.md.parallel_threshold = usize::MAX; // parallel across runs, serial inside
    let c0 = thread_cpu_ns();
    let out = assemble(Protocol::D, &p, &mut |_| {});
    let cpu_s = match (c0, thread_cpu_ns()) {
        (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
        _ => f64::NAN,
    };
    match out {
        Ok(a) => {
            let m = &a.record.measurements;
            Run {
                label: s.label.clone(),
                grains,
                seed,
                phi: m.packing_fraction,
                z_star: m.backbone_coordination,
                f0: m.rattler_fraction,
                steps: a.record.total_steps,
                cpu_s,
                stop: a.record.stop_reason.to_string(),
            }
        }
        Err(e) => Run {
            label: s.label.clone(),
            grains,
            seed,
            phi: f64::NAN,
            z_star: f64::NAN,
            f0: f64::NAN,
            steps: 0,
            cpu_s,
            stop: e.to_string(),
        },
    }
}

/// Mean and r.m.s. deviation (population, as the paper's error bars) of finite values.
fn mean_rms(xs: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Per-setting summary.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The setting.
    pub setting: Setting,
    /// Runs that reached equilibrium.
    pub n: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 mean, r.m.s.
    pub f0: (f64, f64),
    /// Mean steps.
    pub steps: f64,
    /// Mean CPU seconds.
    pub cpu_s: f64,
}

fn summarize(grid: &[Setting], runs: &[Run], grains: usize) -> Vec<Summary> {
    grid.iter()
        .filter_map(|s| {
            let mine: Vec<&Run> = runs
                .iter()
                .filter(|r| r.label == s.label && r.grains == grains)
                .collect();
            let ok: Vec<&Run> = mine
                .iter()
                .copied()
                .filter(|r| r.stop == "equilibrium")
                .collect();
            if mine.is_empty() {
                return None;
            }
            let col = |f: fn(&Run) -> f64| ok.iter().map(|r| f(r)).collect::<Vec<f64>>();
            Some(Summary {
                setting: s.clone(),
                n: ok.len(),
                failed: mine.len() - ok.len(),
                phi: mean_rms(&col(|r| r.phi)),
                z_star: mean_rms(&col(|r| r.z_star)),
                f0: mean_rms(&col(|r| r.f0)),
                steps: mean_rms(&col(|r| r.steps as f64)).0,
                cpu_s: mean_rms(&col(|r| r.cpu_s)).0,
            })
        })
        .collect()
}

/// The Markdown table of the summaries.
pub fn table(sums: &[Summary], grains: usize) -> String {
    let mut t = format!(
        "Protocol D at N = {grains}, P = 10 kPa, μ = 0.3; mean ± r.m.s. over the seeds that \
         reached equilibrium (n). Paper 2005: Φ = 0.606 ± 0.002, z* = 4.62 ± 0.01, \
         f0 = 10.4 ± 0.9 %; PRE 76, 061302 (2007): Φ ≃ 0.593, z* ≃ 4.5.\n\n\
         | sweep | I_max | ζ | gas | n | Φ | z* | f0 (%) | steps | CPU-s |\n\
         |---|---|---|---|---|---|---|---|---|---|\n"
    );
    for s in sums {
        let st = &s.setting;
        let failed = if s.failed > 0 {
            format!(" ({} failed)", s.failed)
        } else {
            String::new()
        };
        t.push_str(&format!(
            "| {} | {:.0e} | {} | {} | {}{} | {:.4} ± {:.4} | {:.3} ± {:.3} | {:.1} ± {:.1} | {:.3e} | {:.0} |\n",
            st.group,
            st.cap,
            st.zeta,
            gas_name(st.gas),
            s.n,
            failed,
            s.phi.0,
            s.phi.1,
            s.z_star.0,
            s.z_star.1,
            100.0 * s.f0.0,
            100.0 * s.f0.1,
            s.steps,
            s.cpu_s
        ));
    }
    t
}

/// Colour and legend of a (ζ, gas) family; the x axis is I_max.
fn family(s: &Setting) -> (String, RGBColor) {
    let thermal = matches!(s.gas, GasVelocities::Thermal { .. });
    let name = format!(
        "ζ = {}, gas {}",
        s.zeta,
        if thermal { "thermal" } else { "at rest" }
    );
    let c = match (s.zeta == ZETA0, s.zeta >= 0.2, thermal) {
        (true, _, false) => palette::GREEN,
        (true, _, true) => palette::RED,
        (false, true, false) => palette::BLUE,
        (false, false, false) => palette::PURPLE,
        (false, _, true) => palette::ORANGE,
    };
    (name, c)
}

/// (I_max, (mean, r.m.s.)) of one setting.
type CapPoint = (f64, (f64, f64));

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    sums: &[Summary],
    title: &str,
    y: fn(&Summary) -> (f64, f64),
    refs: &[(f64, &str)],
) -> Result<()> {
    let e = |e: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    let pts: Vec<CapPoint> = sums
        .iter()
        .filter(|s| s.n > 0)
        .map(|s| (s.setting.cap, y(s)))
        .collect();
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, (m, r)) in &pts {
        lo = lo.min(m - r);
        hi = hi.max(m + r);
    }
    for (v, _) in refs {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let pad = 0.08 * (hi - lo).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((5e-5..0.2f64).log_scale(), (lo - pad)..(hi + pad))
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("assembly inertia-number cap I_max")
        .y_desc(title)
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()
        .map_err(e)?;
    for (v, label) in refs {
        let col = palette::REFERENCE;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(5e-5, *v), (0.2, *v)],
                6,
                4,
                col.stroke_width(1),
            ))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.to_string(),
                (6e-5, *v),
                ("sans-serif", 13).into_font().color(&col),
            )))
            .map_err(e)?;
    }
    let mut fams: BTreeMap<String, (RGBColor, Vec<CapPoint>)> = BTreeMap::new();
    for s in sums.iter().filter(|s| s.n > 0) {
        let (name, c) = family(&s.setting);
        fams.entry(name)
            .or_insert((c, Vec::new()))
            .1
            .push((s.setting.cap, y(s)));
    }
    for (name, (c, mut p)) in fams {
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Families are drawn slightly apart along x so that the bars at I_max = 10⁻³ show.
        let shift = [
            (palette::GREEN, 1.0),
            (palette::RED, 1.12),
            (palette::BLUE, 0.89),
            (palette::PURPLE, 0.8),
        ]
        .into_iter()
        .find(|(k, _)| *k == c)
        .map_or(1.25, |(_, s)| s);
        let xy: Vec<(f64, f64)> = p.iter().map(|(x, (m, _))| (x * shift, *m)).collect();
        if xy.len() > 1 {
            chart
                .draw_series(LineSeries::new(xy.clone(), c.stroke_width(2)))
                .map_err(e)?;
        }
        for (x, (m, r)) in &p {
            chart
                .draw_series(std::iter::once(ErrorBar::new_vertical(
                    x * shift,
                    m - r,
                    *m,
                    m + r,
                    c.stroke_width(2),
                    8,
                )))
                .map_err(e)?;
        }
        chart
            .draw_series(xy.iter().map(|&pt| Circle::new(pt, 5, c.filled())))
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    Ok(())
}

/// The figure: Φ and z* against I_max, one colour per (ζ, gas), the published values dashed.
pub fn figure(sums: &[Summary], grains: usize) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1300, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
        let root = root
            .titled(
                &format!(
                    "protocol D at N = {grains}, 10 kPa: mean ± r.m.s. over seeds against the assembly cap"
                ),
                ("sans-serif", 22),
            )
            .map_err(|e| anyhow!("{e:?}"))?;
        let areas = root.split_evenly((1, 2));
        draw_panel(
            &areas[0],
            sums,
            "packing fraction Φ",
            |s| s.phi,
            &[(0.606, "paper 2005: 0.606"), (0.593, "PRE 2007: 0.593")],
        )?;
        draw_panel(
            &areas[1],
            sums,
            "backbone coordination z*",
            |s| s.z_star,
            &[(4.62, "paper 2005: 4.62"), (4.5, "PRE 2007: 4.5")],
        )?;
        root.present().map_err(|e| anyhow!("{e:?}"))?;
    }
    Ok(svg)
}

fn write(path: &Path, text: &str) -> Result<()> {
    granpack_io::write_atomic(path, text.as_bytes()).map_err(|e| anyhow!("{}: {e}", path.display()))
}

fn report(out: &Path, grid: &[Setting], runs: &[Run], grains: usize) -> Result<()> {
    let sums = summarize(grid, runs, grains);
    let t = table(&sums, grains);
    print!("{t}");
    write(&out.join("table.md"), &t)?;
    write(&out.join("protocol-d.svg"), &figure(&sums, grains)?)?;
    println!("wrote {}", out.display());
    Ok(())
}

/// Entry point.
pub fn main(args: Args) -> Result<()> {
    if args.grains < 2 || args.seeds == 0 || args.slow_seeds == Some(0) {
        eprintln!("error: --grains must be ≥ 2, --seeds and --slow-seeds ≥ 1");
        std::process::exit(2);
    }
    let mut grid = grid();
    let all = grid.clone();
    if !args.only.is_empty() {
        if let Some(bad) = args
            .only
            .iter()
            .find(|l| !grid.iter().any(|s| &s.label == *l))
        {
            eprintln!("error: --only: unknown setting `{bad}` (see --list)");
            std::process::exit(2);
        }
        grid.retain(|s| args.only.contains(&s.label));
    }
    if args.list {
        for s in &grid {
            println!("{:8} {}", s.group, s.label);
        }
        return Ok(());
    }
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    let csv_path = args.out.join("runs.csv");
    let done = match std::fs::read_to_string(&csv_path) {
        Ok(t) => parse_csv(&t)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(anyhow!("{}: {e}", csv_path.display())),
    };
    if args.report_only {
        return report(&args.out, &all, &done, args.grains);
    }
    let mut jobs: Vec<(Setting, u64)> = Vec::new();
    for s in &grid {
        let seeds = if s.cap < 2e-4 {
            args.slow_seeds.unwrap_or(args.seeds)
        } else {
            args.seeds
        };
        for k in 0..seeds {
            let seed = args.seed + k;
            let have = done
                .iter()
                .any(|r| r.label == s.label && r.seed == seed && r.grains == args.grains);
            if !have {
                jobs.push((s.clone(), seed));
            }
        }
    }
    // The slow runs first, so that two workers finish together.
    jobs.sort_by(|a, b| a.0.cap.total_cmp(&b.0.cap));
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    println!(
        "protocol-d: {} runs to do ({} already in {}), N = {}, {threads} threads",
        jobs.len(),
        done.len(),
        csv_path.display(),
        args.grains
    );
    let settings: BTreeMap<String, Setting> =
        all.iter().map(|s| (s.label.clone(), s.clone())).collect();
    let lines =
        Mutex::new(std::fs::read_to_string(&csv_path).unwrap_or_else(|_| format!("{HEADER}\n")));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    let grains = args.grains;
    let results: Vec<Result<()>> = pool.install(|| {
        jobs.par_iter()
            .map(|(s, seed)| {
                let r = run_one(s, grains, *seed);
                println!(
                    "{} seed {}: Φ = {:.4}, z* = {:.3}, f0 = {:.1} %, {} steps, {:.0} CPU-s, {}",
                    s.label,
                    seed,
                    r.phi,
                    r.z_star,
                    100.0 * r.f0,
                    r.steps,
                    r.cpu_s,
                    r.stop
                );
                let mut text = lines.lock().map_err(|_| anyhow!("poisoned lock"))?;
                text.push_str(&csv_line(&r, &settings[&s.label]));
                text.push('\n');
                write(&csv_path, &text)
            })
            .collect()
    });
    results.into_iter().collect::<Result<Vec<()>>>()?;
    let text = std::fs::read_to_string(&csv_path)?;
    report(&args.out, &all, &parse_csv(&text)?, args.grains)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_labels_are_unique_and_vary_one_factor_around_the_default() {
        let g = grid();
        let mut labels: Vec<&str> = g.iter().map(|s| s.label.as_str()).collect();
        labels.sort();
        labels.dedup();
        assert_eq!(labels.len(), g.len());
        for s in g.iter().filter(|s| s.group != "corner") {
            let differs = [
                s.cap != CAP0,
                s.zeta != ZETA0,
                s.gas != GasVelocities::AtRest,
            ];
            assert!(differs.iter().filter(|d| **d).count() <= 1, "{}", s.label);
        }
    }

    #[test]
    fn csv_lines_read_back() {
        let s = setting("gas", 1e-3, 0.98, THERMAL);
        let r = Run {
            label: s.label.clone(),
            grains: 1000,
            seed: 2,
            phi: 0.5908,
            z_star: 4.605,
            f0: 0.114,
            steps: 296250,
            cpu_s: 19.9,
            stop: "equilibrium".into(),
        };
        let text = format!("{HEADER}\n{}\n", csv_line(&r, &s));
        assert_eq!(parse_csv(&text).unwrap(), vec![r]);
        assert!(parse_csv("a,b\n").is_err());
    }
}
