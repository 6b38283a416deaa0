//! The output files of a paper reproduction: table1.{md,csv}, records.{csv,json}, run.json,
//! Figures 1–4 and REPORT.md, written from the records of an ensemble ([`write_all`]).

use crate::Result;
use crate::claims::{self, Claim, Verdict};
use crate::rows::{self, Row};
use crate::run::RunInfo;
use crate::table::{self, TableRow, table_md};
use granpack_io::{write_atomic, write_json};
use granpack_protocol::SampleResult;
use std::path::{Path, PathBuf};

/// File names of the figures.
pub const FIG1: &str = "fig1-density-coordination.svg";
/// Figure 2.
pub const FIG2: &str = "fig2-moduli.svg";
/// Figure 3.
pub const FIG3: &str = "fig3-force-moments.svg";
/// Figure 4 (not in the paper: the wave speeds its conclusion compares with experiment).
pub const FIG4: &str = "fig4-wave-speeds.svg";

/// The claims as a markdown list.
pub fn claims_md(claims: &[Claim]) -> String {
    let mut s = String::new();
    for c in claims {
        s.push_str(&format!(
            "- **{}** — paper: {}.\n  Test: {}.\n  Data: {}.\n",
            c.verdict, c.paper, c.test, c.numbers
        ));
    }
    let count = |v| claims.iter().filter(|c| c.verdict == v).count();
    let info = count(Verdict::Info);
    s.push_str(&format!(
        "\n{} PASS, {} FAIL, {} NO DATA of {} claims{}.\n",
        count(Verdict::Pass),
        count(Verdict::Fail),
        count(Verdict::NoData),
        claims.len() - info,
        if info > 0 {
            format!(" ({info} INFO lines beside them, not counted)")
        } else {
            String::new()
        }
    ));
    s
}

/// REPORT.md.
pub fn report_md(info: &RunInfo, table: &[TableRow], claims: &[Claim], cycle: &[Row]) -> String {
    let mut s = String::from(
        "# granpack: reproduction of Agnolin & Roux (2005), Table 1 and Figures 1–3\n\n",
    );
    s.push_str("## Run\n\n");
    s.push_str(&format!(
        "- command: `{}`\n- preset: {}\n- grains N = {}, samples per protocol = {}, protocols A, B, C, D\n- cycle: 10 kPa → 100 MPa → 10 kPa, ratio √10, 17 states, {}, μ = 0.3; moduli on the ascending branch\n- threads = {}, machine cores = {}, seed of sample 0 = {} (sample k uses seed + k)\n- wall time of the ensemble: {:.1} s ({:.1} min)\n",
        info.command,
        info.preset,
        info.grains,
        info.samples,
        match &info.cycle {
            Some(c) => format!(
                "I ≤ {:e} loading, I ≤ {:e} unloading",
                c.max_inertia, c.unloading_max_inertia
            ),
            None => "inertia caps not recorded in run.json".to_string(),
        },
        info.threads,
        info.cores,
        info.seed,
        info.wall_seconds,
        info.wall_seconds / 60.0
    ));
    let failed_moduli = cycle.iter().filter(|r| r.moduli_error.is_some()).count();
    let not_eq = cycle
        .iter()
        .filter(|r| r.stop_reason != "equilibrium")
        .count();
    s.push_str(&format!(
        "- states recorded: {} ({} not flagged `equilibrium`); moduli failures: {}\n\n",
        cycle.len(),
        not_eq,
        failed_moduli
    ));
    s.push_str(
        "Rattler rule: A's assembled state (Table 1, and state 0 of its cycle) is measured with the frictionless rule (4 contacts), \
since its contacts were formed with μ = 0; every later state, and every state of B, C and D, with the frictional rule (2 contacts), \
since the contacts rearranged under μ = 0.3 (`granpack_protocol::run_cycle`). The rule used is in `records.csv` (`rattler_min_contacts`).\n\n",
    );
    s.push_str("## Table 1 (10 kPa, assembled states, mean ± r.m.s. over samples)\n\n");
    if table.iter().any(|r| r.paper.is_some()) {
        s.push_str("Δ/σ = |ours − paper| / sqrt(σ_ours² + σ_paper²).\n\n");
    }
    s.push_str(&table_md(table));
    s.push_str("\nAlso in [table1.csv](table1.csv).\n\n## Figures\n\n");
    s.push_str(&format!(
        "- [Figure 1: Φ and z* over the cycle]({FIG1})\n- [Figure 2: bulk and shear moduli with Voigt/Reuss bounds]({FIG2})\n- [Figure 3: Z(2) and friction mobilization]({FIG3})\n- [Figure 4: wave speeds V_P, V_S]({FIG4})\n\n![fig1]({FIG1})\n\n![fig2]({FIG2})\n\n![fig3]({FIG3})\n\n![fig4]({FIG4})\n\n"
    ));
    s.push_str("## Qualitative results of the paper (docs/physics.md §8), tested on the data\n\n");
    s.push_str(
        "Means over samples unless stated; thresholds come from the paper's statements, not from these results \
(each test says where its threshold comes from). No claim holds by construction: the paper's G_Voigt = 1.34 B_Voigt, \
true of its formula, is tested through the affine moduli computed from the contact list; rate statements are tested \
on slopes, not end points; the paper's bound formulas (eq. 5–6), which take branch length a and the rigid-limit \
⟨F_N⟩ and so are off by O(h/a) at high P, are compared with B for information (INFO, not counted), while the exact \
bounds from the contact list (B_Reuss,exact ≤ B ≤ B_affine, G ≤ G_affine) are the tests. NO DATA means the records \
lack a quantity (e.g. `bulk_reuss_exact_pa` in records written before it existed). The claims are \
`crates/granpack-report/src/claims.rs` and `claims/moduli.rs`, one function each.\n\n",
    );
    s.push_str(&claims_md(claims));
    s.push_str("\n## Data\n\n- [records.csv](records.csv): one line per (protocol, sample, stage, state index); `stage = assembly` lines are the Table 1 states, `stage = cycle` the 17 states of the cycle (index 0 = the assembled state re-checked at the loading cap); moduli columns empty where not computed.\n- [records.json](records.json): every `SampleResult` in full.\n");
    s
}

/// A group of output files that a run may write (`run.json` is always written).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Output {
    /// table1.md and table1.csv.
    Table,
    /// Figures 1–4 (SVG).
    Figures,
    /// records.csv and records.json.
    Records,
    /// REPORT.md.
    Report,
}

impl Output {
    /// Every group, in the order they are written.
    pub const ALL: [Output; 4] = [
        Output::Table,
        Output::Figures,
        Output::Records,
        Output::Report,
    ];
}

/// Write every output file into `out` (which must exist); returns the paths written. Each file
/// is written atomically.
pub fn write_all(out: &Path, results: &[SampleResult], info: &RunInfo) -> Result<Vec<PathBuf>> {
    write_selected(out, results, info, &Output::ALL)
}

/// Write `run.json` and the files of the groups in `which` into `out` (which must exist);
/// returns the paths written, in the order of [`write_all`]. Each file is written atomically.
pub fn write_selected(
    out: &Path,
    results: &[SampleResult],
    info: &RunInfo,
    which: &[Output],
) -> Result<Vec<PathBuf>> {
    let want = |o: Output| which.contains(&o);
    let (assembly, cycle) = rows::rows(results);
    let paper = crate::reference::paper_table();
    let table = table::table(&assembly, Some(&paper));
    let claims = claims::claims(&cycle);
    let mut written = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = out.join(name);
        write_atomic(&p, bytes)?;
        written.push(p);
        Ok(())
    };
    if want(Output::Table) {
        put("table1.md", table_md(&table).as_bytes())?;
        put("table1.csv", table::table_csv(&table)?.as_bytes())?;
    }
    if want(Output::Records) {
        let mut all = assembly.clone();
        all.extend(cycle.iter().cloned());
        put("records.csv", rows::csv(&all)?.as_bytes())?;
    }
    if want(Output::Report) {
        put(
            "REPORT.md",
            report_md(info, &table, &claims, &cycle).as_bytes(),
        )?;
    }
    let p = out.join("run.json");
    write_json(&p, info)?;
    written.push(p);
    if want(Output::Records) {
        let p = out.join("records.json");
        write_json(&p, results)?;
        written.push(p);
    }
    if want(Output::Figures) {
        for (name, f) in [
            (
                FIG1,
                crate::figures::fig1 as fn(&Path, &[Row]) -> Result<()>,
            ),
            (FIG2, crate::figures::fig2),
            (FIG3, crate::figures::fig3),
            (FIG4, crate::figures::fig4),
        ] {
            let p = out.join(name);
            f(&p, &cycle)?;
            written.push(p);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed quick run's records, inside the repository: the report needs nothing
    /// beside it, and Table 1 carries the paper's columns from the compiled-in reference.
    #[test]
    fn report_of_the_committed_records_has_the_papers_columns_and_every_file() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../paper-figures");
        let results: Vec<SampleResult> = granpack_io::read_json(&dir.join("records.json")).unwrap();
        let info: RunInfo = granpack_io::read_json(&dir.join("run.json")).unwrap();
        let out = tempfile::tempdir().unwrap();
        let written = write_all(out.path(), &results, &info).unwrap();
        assert_eq!(written.len(), 10);
        let table = std::fs::read_to_string(out.path().join("table1.md")).unwrap();
        let header = table.lines().next().unwrap();
        for col in ["Φ (paper)", "z* (paper)", "f0 (%) (paper)", "Δ/σ"] {
            assert!(header.contains(col), "{header}");
        }
        // The paper's A line (6.074 ± 0.002) beside ours.
        assert!(table.contains("| 6.074 ± 0.002 |"), "{table}");
        let report = std::fs::read_to_string(out.path().join("REPORT.md")).unwrap();
        assert!(report.contains(header), "REPORT.md embeds Table 1");
        assert!(report.contains(" PASS, "), "REPORT.md counts the claims");
    }
}
