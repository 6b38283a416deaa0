//! The analysis of granpack's records: everything between the `SampleResult`s of an ensemble
//! and the files a reader opens. Plain functions on plain data, so the xtask, the CLI and any
//! later binding call the same code and the unit tests run on synthetic rows in milliseconds.
//!
//! - [`rows`](mod@rows): records → one flat [`rows::Row`] per equilibrium state; `records.csv` (`csv` +
//!   serde).
//! - [`stats`]: mean ± r.m.s. over samples along the cycle ([`stats::series`]) and effective
//!   exponents d ln X/d ln P ([`stats::exponent`]).
//! - [`table`] and [`reference`](mod@reference): Table 1 and the paper's values, compiled into the crate from
//!   `data/paper-table1.csv` (the report needs no file outside the repository).
//! - [`claims`](mod@claims): the paper's qualitative statements, one small function per claim, each with a
//!   PASS and a FAIL unit test.
//! - [`chart`]: the one chart module (plotters, SVG) with the one palette of every figure of
//!   the project; [`figures`]: Figures 1–4 of the paper reproduction.
//! - [`costs`]: where the time of an ensemble went, from its job directories' stage logs.
//! - [`speed_accuracy`]: the speed-accuracy study's records, analysis, charts and
//!   SPEED-ACCURACY.md.
//! - [`report`]: REPORT.md and [`report::write_all`], which writes every output file.
//!
//! The model these numbers come from, its conventions and the choices where the paper is
//! silent are described in `docs/physics.md`.

pub mod chart;
pub mod claims;
pub mod costs;
pub mod error;
pub mod figures;
pub mod peers;
pub mod pieces;
pub mod protocol_d;
pub mod reference;
pub mod report;
pub mod rows;
pub mod run;
pub mod scale;
pub mod speed_accuracy;
pub mod stability;
pub mod stats;
pub mod synthetic;
pub mod table;

/// The golden files of the renderers' tests (`tests/golden/`): `text` must be the file `name`,
/// byte for byte. `GRANPACK_BLESS=1 cargo test -p granpack-report` rewrites them (review the
/// diff before committing it).
#[cfg(test)]
pub(crate) fn assert_golden(name: &str, text: &str) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("GRANPACK_BLESS").is_some() {
        std::fs::write(&path, text).expect("golden file");
        return;
    }
    let want = std::fs::read_to_string(&path).expect("golden file");
    assert_eq!(text, want, "{name}");
}

pub use claims::{Claim, Verdict, claims};
pub use error::{ReportError, Result};
pub use report::{Output, write_all, write_selected};
pub use rows::{ModuliRow, Row, rows};
pub use run::{RunInfo, RunPiece};
