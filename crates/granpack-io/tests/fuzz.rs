//! Fuzz-style tests of every reader (checkpoint, LAMMPS data and dump, extended XYZ, JSON):
//! arbitrary bytes and random mutations of valid files must give a located error or a
//! physical state — never a panic, a hang or an allocation sized by an unchecked count.
//! `cargo xtask fuzz --cases 100000` runs the same harness longer.

use granpack_io::fuzz::{self, CountingAlloc, Target};
use granpack_io::{Format, IoError, exchange, lammps, xyz};
use std::path::Path;
use std::time::Duration;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Cases per reader in the test suite (seconds in all).
const CASES_PER_TARGET: u64 = 1000;

fn run_all(targets: &[Target], seed: u64) {
    for t in targets {
        for v in &t.valid {
            (t.read)(v).unwrap_or_else(|e| panic!("{}: a valid file is refused: {e}", t.name));
        }
    }
    let cases = CASES_PER_TARGET * targets.len() as u64;
    let r = fuzz::run(
        targets,
        seed,
        cases,
        None,
        Duration::from_secs(20),
        &mut |_| {},
    );
    assert!(r.tracked_allocations, "the counting allocator is installed");
    for f in &r.failures {
        eprintln!("FAILED (seed {seed}) {f}");
    }
    assert!(
        r.ok(),
        "{} failures, first: {:?}",
        r.failures.len(),
        r.failures.first().map(|f| (&f.target, f.index, &f.failure))
    );
    for (name, s) in &r.targets {
        assert_eq!(s.cases, CASES_PER_TARGET, "{name}");
        // The mutations must exercise both paths: some inputs refused, some still accepted.
        assert!(s.refused > 0 && s.accepted > 0, "{name}: {s:?}");
    }
}

#[test]
fn readers_survive_random_and_mutated_input() {
    run_all(&fuzz::default_io_targets(), 17);
}

#[test]
fn json_records_survive_random_and_mutated_input() {
    // What job directories read back: key/value metadata and lists of numbers.
    let meta: std::collections::BTreeMap<String, Vec<f64>> = [
        ("pressure".to_string(), vec![1e4, 2.5e5, 1e8]),
        ("phi".to_string(), vec![0.637, 0.64]),
    ]
    .into_iter()
    .collect();
    let valid = vec![serde_json::to_vec_pretty(&meta).unwrap()];
    run_all(
        &[fuzz::json_target::<
            std::collections::BTreeMap<String, Vec<f64>>,
        >("json", valid)],
        18,
    );
}

fn err(r: Result<granpack_io::Particles, IoError>) -> String {
    r.expect_err("must be refused").to_string()
}

/// The cases of issue 17 that were accepted before: positions and velocities of 1e308, NaN
/// image flags, and a count far beyond the file.
#[test]
fn unphysical_values_are_refused_naming_the_line() {
    let sim = fuzz::sample_simulation(4, 1);
    let p = granpack_io::Particles::from_simulation(&sim);
    let path = Path::new("in.data");
    let data = lammps::write_data(&p);
    let lines: Vec<&str> = data.lines().collect();
    let atom = lines.iter().position(|l| l.starts_with("1 1 ")).unwrap();
    let with = |k: usize, f: &dyn Fn(&str) -> String| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        l[k] = f(&l[k]);
        l.join("\n")
    };
    let set = |k: usize, col: usize, v: &str| {
        with(k, &|s: &str| {
            let mut t: Vec<String> = s.split_whitespace().map(String::from).collect();
            t[col] = v.into();
            t.join(" ")
        })
    };
    let e = err(lammps::parse_data(&set(atom, 4, "1e308"), path));
    assert!(
        e.contains(&format!("line {}: grain 1: position x = 1e308", atom + 1)),
        "{e}"
    );
    let e = err(lammps::parse_data(
        &with(atom, &|s: &str| format!("{s} nan 0 0")),
        path,
    ));
    assert!(
        e.contains(&format!("line {}: image flag ix: `nan`", atom + 1)),
        "{e}"
    );
    let vel = lines.iter().position(|l| *l == "Velocities").unwrap() + 2;
    let e = err(lammps::parse_data(&set(vel, 1, "1e308"), path));
    assert!(
        e.contains(&format!("line {}: grain 1: velocity", vel + 1)),
        "{e}"
    );
    let e = err(lammps::parse_data(&set(atom, 2, "-1e-3"), path));
    assert!(e.contains(&format!("line {}: diameter", atom + 1)), "{e}");
    let e = err(lammps::parse_data(&set(atom, 2, "1"), path));
    assert!(
        e.contains("radius 5e-1 m must be > 0 and below half"),
        "{e}"
    );
    let e = err(lammps::parse_data(&set(atom + 1, 0, "1"), path));
    assert!(
        e.contains(&format!("line {}: atom id 1 appears twice", atom + 2)),
        "{e}"
    );
    // Grains outside the cell by more than one cell length.
    let l = p.cell.lengths.x;
    let e = err(lammps::parse_data(
        &set(atom, 5, &format!("{:e}", 2.5 * l)),
        path,
    ));
    assert!(
        e.contains("position y") && e.contains("outside the cell"),
        "{e}"
    );
    // A count beyond the file, in each format: refused before anything is allocated for it.
    let huge = "18446744073709551615";
    let x = xyz::write_xyz(&p);
    let x = x.replacen(&format!("{}\n", p.len()), &format!("{huge}\n"), 1);
    assert!(
        err(xyz::parse_xyz(&x, path)).contains("line 1: 18446744073709551615 grains announced")
    );
    let d = lammps::write_dump(&p, 0);
    let d = d.replacen(
        &format!("ATOMS\n{}\n", p.len()),
        &format!("ATOMS\n{huge}\n"),
        1,
    );
    assert!(
        err(lammps::parse_dump(&d, path)).contains("line 4: 18446744073709551615 atoms announced")
    );
    // Binary junk names the line of the first byte that is not UTF-8.
    let e = err(exchange::parse(b"1\nabc\xff\n", Format::Xyz, path));
    assert!(e.contains("line 2: byte 5 is not UTF-8"), "{e}");
}

/// The physical checks never change what a valid file gives (round trips stay bit-exact; the
/// round-trip tests in tests/exchange.rs compare every value).
#[test]
fn valid_boundary_values_are_accepted() {
    let sim = fuzz::sample_simulation(4, 2);
    let mut p = granpack_io::Particles::from_simulation(&sim);
    let l = p.cell.lengths;
    // Unwrapped by one period in each direction: accepted and wrapped back.
    p.positions[0] += l;
    p.positions[1] -= 0.99 * l;
    let back = xyz::parse_xyz(&xyz::write_xyz(&p), Path::new("b.xyz")).unwrap();
    assert_eq!(back.positions[0], p.cell.wrap(p.positions[0]));
    assert_eq!(back.positions[1], p.cell.wrap(p.positions[1]));
}

/// The harness itself: a reader that panics, allocates by an unchecked count, gives an error
/// naming nothing, or hangs, is caught.
#[test]
fn the_harness_detects_panics_allocations_unlocated_errors_and_hangs() {
    use granpack_io::fuzz::{Failure, Kind};
    use std::sync::Arc;
    let target = |read: fuzz::ReadFn| Target {
        name: "synthetic",
        valid: vec![b"3 atoms\n1 2 3\n".to_vec()],
        kind: Kind::Text,
        read,
    };
    let first = |read: fuzz::ReadFn, limit_ms: u64| {
        let r = fuzz::run(
            &[target(read)],
            1,
            20,
            None,
            Duration::from_millis(limit_ms),
            &mut |_| {},
        );
        r.failures.first().map(|f| f.failure.clone())
    };
    let panics = first(Arc::new(|_: &[u8]| panic!("boom")), 5000);
    assert!(matches!(panics, Some(Failure::Panic(m)) if m == "boom"));
    let big = first(
        Arc::new(|_: &[u8]| {
            let v: Vec<u8> = Vec::with_capacity(64 << 20);
            std::hint::black_box(&v);
            Ok(())
        }),
        5000,
    );
    assert!(matches!(big, Some(Failure::Allocation { bytes, .. }) if bytes == 64 << 20));
    let vague = first(Arc::new(|_: &[u8]| Err("something is wrong".into())), 5000);
    assert!(matches!(vague, Some(Failure::Unlocated(_))));
    let hangs = first(
        Arc::new(|_: &[u8]| {
            std::thread::sleep(Duration::from_millis(500));
            Ok(())
        }),
        50,
    );
    assert_eq!(hangs, Some(Failure::Hang));
}
