//! A fuzz harness on stable Rust for granpack's readers (the test suite runs a few thousand
//! cases, `cargo xtask fuzz` as many as asked).
//!
//! Each case is reproducible from `(seed, index)`: its random stream is
//! `Rng::stream(seed, index)`, which picks a [`Target`] (round robin), one of its valid files,
//! and either arbitrary bytes or 1–3 [`mutate`]-ions of the valid file (truncation, bit flips,
//! swapped lines or fields, a number replaced by NaN, infinity, 1e308, 0, a negative value or a
//! huge count, a line deleted or duplicated, random bytes inserted; for binary checkpoints also
//! payload words overwritten with such values and the header's length and hash recomputed, so
//! that the mutation reaches the decoder and the state checks).
//!
//! The harness requires of every case ([`Failure`] otherwise):
//! - **no panic**: the reader runs under `catch_unwind`, to detect a panic, not to hide it;
//! - **no hang**: the case runs on a worker thread and must finish within the time limit;
//! - **no allocation proportional to an unchecked count**: with [`CountingAlloc`] as the
//!   binary's global allocator, no single allocation may exceed
//!   [`ALLOCATION_SLACK`] + [`ALLOCATION_PER_BYTE`] × the input size;
//! - **a located error**: a refusal of a text file must name a line (`line N`); any refusal
//!   must name the input (the harness passes the path `fuzz-input`).

use granpack_core::Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The path label every case's reader gets; refusals must name it.
pub const INPUT: &str = "fuzz-input";
/// Fixed allowance for a single allocation (bytes): serde preallocates at most 1 MiB for a
/// sequence whose length it has not checked, the MD driver's neighbour grid is sized by the
/// cell.
pub const ALLOCATION_SLACK: usize = 8 << 20;
/// Allowance per input byte for a single allocation: a line is a 16-byte `&str`, a grain
/// parsed from ≥ 8 bytes of text takes ≤ 4 × 24 + 8 bytes in [`crate::Particles`].
pub const ALLOCATION_PER_BYTE: usize = 64;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

/// A global allocator that records, per thread, the largest single allocation request (then
/// delegates to the system allocator). Declare it in the fuzzing binary:
/// `#[global_allocator] static A: granpack_io::fuzz::CountingAlloc = granpack_io::fuzz::CountingAlloc;`
pub struct CountingAlloc;

#[allow(unsafe_code)]
// SAFETY: every call is forwarded unchanged to `System`; the bookkeeping touches only
// const-initialised thread-locals without destructors (no allocation, no reentrancy).
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

fn note(size: usize) {
    let _ = LARGEST.try_with(|l| {
        if size > l.get() {
            l.set(size)
        }
    });
}

/// A reader: the bytes (labelled [`INPUT`]) accepted (`Ok`) or refused (the error message).
pub type ReadFn = Arc<dyn Fn(&[u8]) -> Result<(), String> + Send + Sync>;

/// A reader under test: valid example files and the function that reads one.
#[derive(Clone)]
pub struct Target {
    /// Its name in the report.
    pub name: &'static str,
    /// Valid files (bytes) the mutations start from.
    pub valid: Vec<Vec<u8>>,
    /// Binary (checkpoint) or text: chooses the mutations, and text refusals must name a line.
    pub kind: Kind,
    /// Read the bytes (labelled [`INPUT`]): `Ok` if accepted, else the error message.
    pub read: ReadFn,
}

/// Binary or text input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A granpack checkpoint (header + postcard payload).
    Checkpoint,
    /// A text file whose errors name a line.
    Text,
    /// JSON read with serde_json (its errors name line and column).
    Json,
    /// A TOML file (a scene) whose errors name `file:line:column` or the field.
    Toml,
}

/// What went wrong in a case.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// The reader panicked.
    Panic(String),
    /// The case did not finish within the time limit (the run stops there).
    Hang,
    /// A single allocation larger than allowed for the input size.
    Allocation {
        /// Bytes requested.
        bytes: usize,
        /// Input size.
        input: usize,
    },
    /// A refusal that names neither the input nor (text) a line.
    Unlocated(String),
}

/// A failed case, reproducible from `seed` and `index`.
#[derive(Debug, Clone)]
pub struct CaseFailure {
    /// The target's name.
    pub target: &'static str,
    /// The case index.
    pub index: u64,
    /// What went wrong.
    pub failure: Failure,
    /// The input (for the report and a regression test).
    pub input: Vec<u8>,
}

impl std::fmt::Display for CaseFailure {
    /// `TARGET case K: FAILURE`, then the first 300 bytes of the input (lossy UTF-8).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} case {}: {:?}\n  input (first 300 bytes): {:?}",
            self.target,
            self.index,
            self.failure,
            String::from_utf8_lossy(&self.input[..self.input.len().min(300)])
        )
    }
}

/// Counts per target.
#[derive(Debug, Clone, Default)]
pub struct TargetStats {
    /// Cases run.
    pub cases: u64,
    /// Inputs accepted.
    pub accepted: u64,
    /// Inputs refused with a located error.
    pub refused: u64,
    /// Failed cases.
    pub failed: u64,
    /// Slowest case: (seconds, index).
    pub slowest: (f64, u64),
    /// Largest single allocation seen (bytes) and the input size of that case.
    pub largest_allocation: (usize, usize),
}

/// The result of a run.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Per target, in the order given.
    pub targets: Vec<(&'static str, TargetStats)>,
    /// The failed cases (at most 20 kept).
    pub failures: Vec<CaseFailure>,
    /// A few refusal messages per target (the first 3 distinct), to show what errors look like.
    pub samples: Vec<(&'static str, String)>,
    /// Whether allocations were tracked ([`CountingAlloc`] installed).
    pub tracked_allocations: bool,
    /// Seconds for the whole run.
    pub seconds: f64,
}

impl Report {
    /// True if no case failed.
    pub fn ok(&self) -> bool {
        self.failures.is_empty() && self.targets.iter().all(|(_, s)| s.failed == 0)
    }
}

const SPECIALS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e-308",
    "5e-324",
    "0",
    "-0",
    "-1",
    "-1e-3",
    "1e300",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "4294967296",
    "99999999999999999999999999",
    "1000000000000",
    "0x10",
    "",
    "1e",
    "--1",
    "+5",
];

const SPECIAL_F64: &[f64] = &[
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    0.0,
    -1.0,
    -1e-3,
    1e300,
    5e-324,
];

fn pick<'a, T>(rng: &mut Rng, v: &'a [T]) -> &'a T {
    &v[rng.below(v.len() as u64) as usize]
}

/// Byte ranges of the whitespace-separated tokens of `text`.
fn tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &c) in b.iter().enumerate() {
        let ws = c.is_ascii_whitespace();
        match (start, ws) {
            (None, false) => start = Some(i),
            (Some(s), true) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, b.len()));
    }
    out
}

/// Byte ranges of the lines of `b`, each with its newline.
fn line_ranges(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        out.push((s, b.len()));
    }
    out
}

fn splice(b: &[u8], (s, e): (usize, usize), with: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(b.len() + with.len());
    out.extend_from_slice(&b[..s]);
    out.extend_from_slice(with);
    out.extend_from_slice(&b[e..]);
    out
}

/// One random mutation of `b` (text or binary alike; [`mutate_checkpoint`] adds the
/// checkpoint-aware ones).
pub fn mutate(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    if b.is_empty() {
        return (0..rng.below(64)).map(|_| rng.next_u64() as u8).collect();
    }
    let n = b.len() as u64;
    match rng.below(10) {
        // Truncation.
        0 => b[..rng.below(n) as usize].to_vec(),
        // Bit flips.
        1 => {
            let mut out = b.to_vec();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(n) as usize;
                out[i] ^= 1 << rng.below(8);
            }
            out
        }
        // A number replaced by a special value (NaN, infinity, 1e308, 0, negative, huge count).
        2..=4 => {
            let t = tokens(b);
            if t.is_empty() {
                return b.to_vec();
            }
            let &(s, e) = pick(rng, &t);
            let with = match rng.below(4) {
                0 => {
                    let mut neg = b"-".to_vec();
                    neg.extend_from_slice(&b[s..e]);
                    neg
                }
                _ => pick(rng, SPECIALS).as_bytes().to_vec(),
            };
            splice(b, (s, e), &with)
        }
        // Two fields of a line swapped.
        5 => {
            let lines = line_ranges(b);
            let &(ls, le) = pick(rng, &lines);
            let t: Vec<(usize, usize)> = tokens(&b[ls..le])
                .into_iter()
                .map(|(s, e)| (s + ls, e + ls))
                .collect();
            if t.len() < 2 {
                return b.to_vec();
            }
            let (i, j) = (
                rng.below(t.len() as u64) as usize,
                rng.below(t.len() as u64) as usize,
            );
            let (a, c) = (t[i.min(j)], t[i.max(j)]);
            if a == c {
                return b.to_vec();
            }
            let mut out = b[..a.0].to_vec();
            out.extend_from_slice(&b[c.0..c.1]);
            out.extend_from_slice(&b[a.1..c.0]);
            out.extend_from_slice(&b[a.0..a.1]);
            out.extend_from_slice(&b[c.1..]);
            out
        }
        // Two lines swapped.
        6 => {
            let lines = line_ranges(b);
            let (i, j) = (
                rng.below(lines.len() as u64) as usize,
                rng.below(lines.len() as u64) as usize,
            );
            let mut order: Vec<usize> = (0..lines.len()).collect();
            order.swap(i, j);
            order
                .iter()
                .flat_map(|&k| b[lines[k].0..lines[k].1].iter().copied())
                .collect()
        }
        // A line deleted or duplicated (a duplicate id, a count that no longer matches).
        7 => {
            let lines = line_ranges(b);
            let &(s, e) = pick(rng, &lines);
            if rng.below(2) == 0 {
                splice(b, (s, e), b"")
            } else {
                splice(b, (s, s), &b[s..e])
            }
        }
        // Random bytes inserted.
        8 => {
            let at = rng.below(n + 1) as usize;
            let junk: Vec<u8> = (0..1 + rng.below(16))
                .map(|_| rng.next_u64() as u8)
                .collect();
            splice(b, (at, at), &junk)
        }
        // A region duplicated or dropped.
        _ => {
            let s = rng.below(n) as usize;
            let e = (s + 1 + rng.below(256) as usize).min(b.len());
            if rng.below(2) == 0 {
                splice(b, (s, e), b"")
            } else {
                splice(b, (e, e), &b[s..e])
            }
        }
    }
}

/// A checkpoint-aware mutation: payload words overwritten with special doubles, the version or
/// the announced length changed, or a plain [`mutate`]; then, most of the time, the header's
/// length and hash recomputed so the mutation reaches the decoder.
pub fn mutate_checkpoint(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    let header = crate::HEADER;
    let mut out = match rng.below(4) {
        0 if b.len() > header + 8 => {
            let mut out = b.to_vec();
            for _ in 0..1 + rng.below(3) {
                let at = header + rng.below((b.len() - header - 8) as u64) as usize;
                out[at..at + 8].copy_from_slice(&pick(rng, SPECIAL_F64).to_le_bytes());
            }
            out
        }
        1 if b.len() >= header => {
            let mut out = b.to_vec();
            if rng.below(2) == 0 {
                let v = *pick(rng, &[0u32, 1, 5, 7, 99, u32::MAX]);
                out[8..12].copy_from_slice(&v.to_le_bytes());
            } else {
                out[12..20].copy_from_slice(&rng.next_u64().to_le_bytes());
            }
            return out;
        }
        _ => mutate(b, rng),
    };
    if out.len() >= header && rng.below(4) != 0 {
        let len = (out.len() - header) as u64;
        out[12..20].copy_from_slice(&len.to_le_bytes());
        let h = crate::fnv1a(&out[header..]);
        out[20..28].copy_from_slice(&h.to_le_bytes());
    }
    out
}

/// The input of case `index` of a run with `seed` over `targets`: (target index, bytes).
pub fn case_input(targets: &[Target], seed: u64, index: u64) -> (usize, Vec<u8>) {
    let t = (index % targets.len() as u64) as usize;
    let target = &targets[t];
    let mut rng = Rng::stream(seed, index);
    let valid = pick(&mut rng, &target.valid).clone();
    if rng.below(16) == 0 {
        let n = rng.below(512);
        return (t, (0..n).map(|_| rng.next_u64() as u8).collect());
    }
    let mut b = valid;
    for _ in 0..1 + rng.below(3) {
        b = match target.kind {
            Kind::Checkpoint => mutate_checkpoint(&b, &mut rng),
            Kind::Text | Kind::Json | Kind::Toml => mutate(&b, &mut rng),
        };
    }
    (t, b)
}

fn located(kind: Kind, msg: &str) -> bool {
    let names_line = |m: &str| {
        m.match_indices("line ")
            .any(|(i, _)| m[i + 5..].starts_with(|c: char| c.is_ascii_digit()))
    };
    match kind {
        Kind::Checkpoint => msg.contains(INPUT),
        // A whole-file error (a count, a missing section, the box) names the field instead.
        Kind::Text => {
            msg.contains(INPUT)
                && (names_line(msg)
                    || msg.contains('`')
                    || ["box", "cell", "grain", "densit"]
                        .iter()
                        .any(|w| msg.contains(w)))
        }
        Kind::Json => names_line(msg) || msg.contains("EOF"),
        // `fuzz-input:3:9: ...`, or a whole-file error naming the `field`.
        Kind::Toml => {
            let place = msg.strip_prefix(INPUT).and_then(|m| m.strip_prefix(':'));
            let line_col = place.is_some_and(|m| {
                let mut it = m.splitn(3, ':');
                let num = |x: Option<&str>| {
                    x.is_some_and(|x| !x.is_empty() && x.bytes().all(|c| c.is_ascii_digit()))
                };
                num(it.next()) && num(it.next())
            });
            msg.starts_with(INPUT) && (line_col || msg.contains('`'))
        }
    }
}

struct Done {
    outcome: Result<Result<(), String>, String>,
    seconds: f64,
    largest: usize,
}

/// Run `cases` cases from `seed` (or only case `only`), each within `limit`. `progress` is
/// called every 1000 cases with the number done.
pub fn run(
    targets: &[Target],
    seed: u64,
    cases: u64,
    only: Option<u64>,
    limit: Duration,
    progress: &mut dyn FnMut(u64),
) -> Report {
    let start = Instant::now();
    let mut report = Report {
        targets: targets
            .iter()
            .map(|t| (t.name, TargetStats::default()))
            .collect(),
        ..Report::default()
    };
    let (job_tx, job_rx) = mpsc::channel::<(usize, Vec<u8>)>();
    let (done_tx, done_rx) = mpsc::channel::<Done>();
    let readers: Vec<_> = targets.iter().map(|t| Arc::clone(&t.read)).collect();
    let worker = std::thread::spawn(move || {
        report_tracking(&done_tx);
        for (t, input) in job_rx {
            let read = Arc::clone(&readers[t]);
            LARGEST.with(|l| l.set(0));
            let t0 = Instant::now();
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&input)))
                .map_err(|p| {
                    p.downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_else(|| "(non-string panic)".into())
                });
            let seconds = t0.elapsed().as_secs_f64();
            let largest = LARGEST.with(Cell::get);
            if done_tx
                .send(Done {
                    outcome,
                    seconds,
                    largest,
                })
                .is_err()
            {
                return;
            }
        }
    });
    report.tracked_allocations = done_rx.recv().is_ok_and(|d| d.largest >= 1);
    let indices: Box<dyn Iterator<Item = u64>> = match only {
        Some(k) => Box::new(std::iter::once(k)),
        None => Box::new(0..cases),
    };
    let mut done_count = 0;
    for index in indices {
        let (t, input) = case_input(targets, seed, index);
        let kind = targets[t].kind;
        let size = input.len();
        job_tx.send((t, input.clone())).expect("fuzz worker alive");
        let stats = &mut report.targets[t].1;
        stats.cases += 1;
        let fail = |f: Failure, report: &mut Vec<CaseFailure>| {
            if report.len() < 20 {
                report.push(CaseFailure {
                    target: targets[t].name,
                    index,
                    failure: f,
                    input: input.clone(),
                });
            }
        };
        let Ok(done) = done_rx.recv_timeout(limit) else {
            stats.failed += 1;
            fail(Failure::Hang, &mut report.failures);
            break; // the worker is stuck; nothing more can run
        };
        if done.seconds > stats.slowest.0 {
            stats.slowest = (done.seconds, index);
        }
        if done.largest > stats.largest_allocation.0 {
            stats.largest_allocation = (done.largest, size);
        }
        let mut failed = None;
        match done.outcome {
            Err(p) => failed = Some(Failure::Panic(p)),
            Ok(Ok(())) => stats.accepted += 1,
            Ok(Err(msg)) => {
                if located(kind, &msg) {
                    stats.refused += 1;
                    let n = report
                        .samples
                        .iter()
                        .filter(|(name, _)| *name == targets[t].name)
                        .count();
                    if n < 3 && !report.samples.iter().any(|(_, m)| *m == msg) {
                        report.samples.push((targets[t].name, msg));
                    }
                } else {
                    failed = Some(Failure::Unlocated(msg));
                }
            }
        }
        if done.largest > ALLOCATION_SLACK + ALLOCATION_PER_BYTE * size {
            failed.get_or_insert(Failure::Allocation {
                bytes: done.largest,
                input: size,
            });
        }
        if let Some(f) = failed {
            stats.failed += 1;
            fail(f, &mut report.failures);
        }
        done_count += 1;
        if done_count % 1000 == 0 {
            progress(done_count);
        }
    }
    drop(job_tx);
    if report
        .failures
        .last()
        .is_none_or(|f| f.failure != Failure::Hang)
    {
        let _ = worker.join();
    }
    report.seconds = start.elapsed().as_secs_f64();
    report
}

/// First message of the worker: one allocation of 1 byte, seen by the tracker if installed.
fn report_tracking(done: &mpsc::Sender<Done>) {
    LARGEST.with(|l| l.set(0));
    let b = std::hint::black_box(Box::new(0u8));
    drop(b);
    let _ = done.send(Done {
        outcome: Ok(Ok(())),
        seconds: 0.0,
        largest: LARGEST.with(Cell::get),
    });
}

/// The readers of granpack-io as fuzz targets, from valid files: a checkpoint (read and
/// rebuilt into a simulation, as `granpack` loads a state), LAMMPS data and dump, extended
/// XYZ (parsed and built into a simulation, as `granpack import` does).
pub fn io_targets(
    checkpoints: Vec<Vec<u8>>,
    data: Vec<Vec<u8>>,
    dump: Vec<Vec<u8>>,
    xyz: Vec<Vec<u8>>,
) -> Vec<Target> {
    use crate::Format;
    let path = Path::new(INPUT);
    let exchange = |name, valid, format: Format| Target {
        name,
        valid,
        kind: Kind::Text,
        read: Arc::new(move |b: &[u8]| {
            let p = crate::exchange::parse(b, format, path).map_err(|e| e.to_string())?;
            // As `granpack import` reports a state the MD driver refuses.
            p.to_simulation(granpack_md::MdParams::default(), 1e4, path)
                .map(drop)
                .map_err(|e| match e {
                    crate::ImportError::Io(e) => e.to_string(),
                    crate::ImportError::Md(e) => format!("{INPUT}: not a valid state: {e}"),
                })
        }),
    };
    vec![
        Target {
            name: "checkpoint",
            valid: checkpoints,
            kind: Kind::Checkpoint,
            read: Arc::new(move |b: &[u8]| {
                let c = crate::decode_checkpoint(b, path).map_err(|e| e.to_string())?;
                granpack_md::Simulation::from_state(c.state)
                    .map(drop)
                    .map_err(|e| format!("{INPUT}: invalid state: {e}"))
            }),
        },
        exchange("lammps-data", data, Format::LammpsData),
        exchange("lammps-dump", dump, Format::LammpsDump),
        exchange("xyz", xyz, Format::Xyz),
    ]
}

/// A JSON target: the bytes parsed as `T` with serde_json, as job directories read their
/// records back.
pub fn json_target<T: serde::de::DeserializeOwned + 'static>(
    name: &'static str,
    valid: Vec<Vec<u8>>,
) -> Target {
    Target {
        name,
        valid,
        kind: Kind::Json,
        read: Arc::new(|b: &[u8]| {
            serde_json::from_slice::<T>(b)
                .map(drop)
                .map_err(|e| format!("{INPUT}: {e}"))
        }),
    }
}

/// A small valid state for the fuzz targets: a compressed, jittered simple cubic lattice of
/// `k³` slightly polydisperse grains with random velocities, run 30 steps so that it has
/// contacts, tangential histories and spins.
pub fn sample_simulation(k: usize, seed: u64) -> granpack_md::Simulation {
    use glam::DVec3;
    use granpack_core::{Cell, Grains, Material};
    let a = 1e-3;
    let h = 3e-5;
    let spacing = a - h;
    let cell = Cell::cubic(spacing * k as f64);
    let mut rng = Rng::new(seed);
    let mut pos = Vec::new();
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                let j = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5;
                pos.push((DVec3::new(x as f64, y as f64, z as f64) + 0.5) * spacing + j * 0.3 * h);
            }
        }
    }
    let n = pos.len();
    let radii = (0..n)
        .map(|_| 0.5 * a * (1.0 + 0.01 * (rng.uniform() - 0.5)))
        .collect();
    let mut g = Grains::at_rest(pos, radii, &Material::default());
    for v in g.velocities.iter_mut() {
        *v = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.01;
    }
    let mut sim = granpack_md::Simulation::new(
        cell,
        g,
        granpack_md::MdParams::default(),
        granpack_md::StressTarget::fixed_cell(5e4),
    )
    .expect("the sample is a valid state");
    sim.run_steps(30);
    sim
}

/// [`io_targets`] with valid files made from two [`sample_simulation`]s (4³ grains).
pub fn default_io_targets() -> Vec<Target> {
    use crate::{Checkpoint, Particles, encode_checkpoint, lammps, xyz};
    let sims = [sample_simulation(4, 1), sample_simulation(4, 2)];
    let mut ck = Vec::new();
    let (mut data, mut dump, mut xy) = (Vec::new(), Vec::new(), Vec::new());
    for (k, sim) in sims.iter().enumerate() {
        let mut meta = std::collections::BTreeMap::new();
        meta.insert("protocol".to_string(), "A".to_string());
        meta.insert("seed".to_string(), k.to_string());
        ck.push(encode_checkpoint(&Checkpoint {
            state: sim.state().clone(),
            rng: Rng::new(k as u64),
            meta,
        }));
        let p = Particles::from_simulation(sim);
        data.push(lammps::write_data(&p).into_bytes());
        dump.push(lammps::write_dump(&p, 30).into_bytes());
        xy.push(xyz::write_xyz(&p).into_bytes());
    }
    io_targets(ck, data, dump, xy)
}
