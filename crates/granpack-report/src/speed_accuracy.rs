//! The speed-accuracy study's analysis (`docs/physics.md` §9): from the raw records of a run
//! (`results.json`, [`Raw`]) to the points of each knob's sweep, the accuracy targets, the
//! verdicts, one SVG chart per knob (the one chart module, [`crate::chart::cost`]),
//! `points.csv` and `SPEED-ACCURACY.md`. The runs that produce the records are
//! `granpack_studies::speed_accuracy`; [`write_report`] redraws everything from records alone.
//!
//! - [`records`]: the raw record types ([`Raw`], [`Meta`], [`Knobs`], [`SampleRow`],
//!   [`SegRow`], …).
//! - [`analysis`]: errors against each sweep's reference, targets from the seed-to-seed spread,
//!   Pareto fronts and the recommendation rule ([`analysis::analyze`]).
//! - [`report`]: the charts, `points.csv` and the markdown report ([`report::write_all`]).
//! - [`error`] holds [`SpeedAccuracyError`], the one error type of the analysis.

pub mod analysis;
pub mod error;
pub mod records;
pub mod report;

pub use analysis::{Analysis, KnobPoint, analyze};
pub use error::SpeedAccuracyError;
pub use records::{
    Cost, DRIFT_DURATION, Drift, JUDGED, Knobs, Meta, ModuliRun, QUICK_CAP, Quantities, Raw,
    SampleRow, SegKey, SegRaw, SegRow, WithWithout,
};

use std::path::Path;

/// Analyse `raw` and write its charts, `points.csv` and `SPEED-ACCURACY.md` into `out` (which
/// must exist). `redrawn`: the command line when the report is redrawn from a previous
/// `results.json` (said at the end of the report).
pub fn write_report(out: &Path, raw: &Raw, redrawn: Option<&str>) -> error::Result<Analysis> {
    let an = analyze(raw)?;
    report::write_all(out, raw, &an, redrawn)?;
    Ok(an)
}
