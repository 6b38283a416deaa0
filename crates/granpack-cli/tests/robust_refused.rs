//! The table of refused inputs (docs/refused-inputs.md) is generated from this test's cases:
//! every case runs the real `granpack` binary on a bad command-line value, scene file, imported
//! file, checkpoint or job-directory record, and must exit with status 2, print one clear error (no
//! panic) and leave its directory as it was. The test then regenerates the table and compares
//! it with the committed file, so the table cannot go stale:
//! `GRANPACK_BLESS=1 cargo test -p granpack-cli --test robust_refused` rewrites it.

use granpack_core::Rng;
use granpack_io::{Checkpoint, Particles, encode_checkpoint, fuzz, lammps, xyz};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "robust_refused/record_cases.rs"]
mod record_cases;
#[path = "robust_refused/scene_cases.rs"]
mod scene_cases;

/// One refused input.
struct Case {
    /// Section of the table.
    kind: &'static str,
    /// What is wrong, in words.
    what: &'static str,
    /// Files to create in the case's directory first (name, bytes).
    files: Vec<(&'static str, Vec<u8>)>,
    /// Arguments; `$DIR` is the case's directory.
    args: Vec<&'static str>,
}

/// The valid inputs the bad ones are made from.
struct Fixtures {
    ckpt: Checkpoint,
    data: String,
    dump: String,
    xyz: String,
}

fn fixtures() -> Fixtures {
    let sim = fuzz::sample_simulation(4, 1);
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), "A".to_string());
    meta.insert("seed".to_string(), "1".to_string());
    meta.insert("frictional_rule".to_string(), "true".to_string());
    let p = Particles::from_simulation(&sim);
    Fixtures {
        ckpt: Checkpoint {
            state: sim.state().clone(),
            rng: Rng::new(1),
            meta,
        },
        data: lammps::write_data(&p),
        dump: lammps::write_dump(&p, 0),
        xyz: xyz::write_xyz(&p),
    }
}

/// `text` with its line `k` (0-based) replaced by `f(line)`.
fn edit_line(text: &str, k: usize, f: impl Fn(&str) -> String) -> Vec<u8> {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[k] = f(&lines[k]);
    (lines.join("\n") + "\n").into_bytes()
}

/// `text` with field `col` of line `k` set to `v`.
fn set_field(text: &str, k: usize, col: usize, v: &str) -> Vec<u8> {
    edit_line(text, k, |l| {
        let mut t: Vec<&str> = l.split_whitespace().collect();
        t[col] = v;
        t.join(" ")
    })
}

fn line_of(text: &str, start: &str) -> usize {
    text.lines().position(|l| l.starts_with(start)).unwrap()
}

fn ckpt_with(f: &Fixtures, edit: impl Fn(&mut Checkpoint)) -> Vec<u8> {
    let mut c = f.ckpt.clone();
    edit(&mut c);
    encode_checkpoint(&c)
}

fn cases(f: &Fixtures) -> Vec<Case> {
    let good = encode_checkpoint(&f.ckpt);
    let no_meta = ckpt_with(f, |c| c.meta.clear());
    let version = |v: u32| {
        let mut b = good.clone();
        b[8..12].copy_from_slice(&v.to_le_bytes());
        b
    };
    let (older, newer) = (
        version(granpack_io::CHECKPOINT_VERSION - 1),
        version(granpack_io::CHECKPOINT_VERSION + 1),
    );
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    let data_atom = line_of(&f.data, "1 1 ");
    let data_vel = line_of(&f.data, "Velocities") + 2;
    let dump_atom = line_of(&f.dump, "ITEM: ATOMS") + 1;
    let xyz_atom = 2;
    let huge = "18446744073709551615";
    let cli = "command line";
    let ck = "checkpoint";
    let imp = "imported file";
    let c = |kind, what, files: Vec<(&'static str, Vec<u8>)>, args: Vec<&'static str>| Case {
        kind,
        what,
        files,
        args,
    };
    let good_ckpt = || ("a.ckpt", good.clone());
    let step = |extra: &[&'static str]| {
        let mut a = vec!["step", "$DIR/a.ckpt"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", "$DIR/out.ckpt"]);
        a
    };
    let cycle = |extra: &[&'static str]| {
        let mut a = vec!["cycle", "--from", "$DIR/a.ckpt"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", "$DIR/out"]);
        a
    };
    let import = |format: &'static str, name: &'static str| {
        vec!["import", name, "--format", format, "--out", "$DIR/out.ckpt"]
    };
    let data = |bytes: Vec<u8>| vec![("in.data", bytes)];
    let dump = |bytes: Vec<u8>| vec![("in.dump", bytes)];
    let xyzf = |bytes: Vec<u8>| vec![("in.xyz", bytes)];
    let imp_data = import("lammps-data", "$DIR/in.data");
    let imp_dump = import("lammps-dump", "$DIR/in.dump");
    let imp_xyz = import("xyz", "$DIR/in.xyz");
    let assemble = |extra: &[&'static str]| {
        let mut a = vec!["assemble"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", "$DIR/out"]);
        a
    };
    let hs = |g: &'static str, phi: &'static str, k: &'static str| {
        vec![
            "hard-spheres",
            "--grains",
            g,
            "--phi",
            phi,
            "--collisions-per-grain",
            k,
            "--out",
            "$DIR/out",
        ]
    };
    vec![
        // Command-line values.
        c(
            cli,
            "unknown protocol",
            vec![],
            assemble(&["--protocol", "E"]),
        ),
        c(
            cli,
            "one grain",
            vec![],
            assemble(&["--protocol", "A", "--grains", "1"]),
        ),
        c(
            cli,
            "grain count not a number",
            vec![],
            assemble(&["--protocol", "A", "--grains", "abc"]),
        ),
        c(
            cli,
            "Poisson ratio ≥ 0.5",
            vec![],
            assemble(&["--protocol", "A", "--poisson-ratio", "0.7"]),
        ),
        c(
            cli,
            "negative Young modulus",
            vec![],
            assemble(&["--protocol", "A", "--young-modulus=-5"]),
        ),
        c(
            cli,
            "NaN pressure",
            vec![],
            assemble(&["--protocol", "D", "--pressure", "nan"]),
        ),
        c(
            cli,
            "negative friction",
            vec![],
            assemble(&["--protocol", "A", "--friction=-0.1"]),
        ),
        c(
            cli,
            "zero density",
            vec![],
            assemble(&["--protocol", "A", "--density", "0"]),
        ),
        c(
            cli,
            "--from with a protocol other than C",
            vec![good_ckpt()],
            assemble(&["--protocol", "B", "--from", "$DIR/a.ckpt"]),
        ),
        c(
            cli,
            "output directory exists and is not empty",
            vec![("out/keep.txt", b"x".to_vec())],
            assemble(&["--protocol", "A", "--grains", "50"]),
        ),
        c(
            cli,
            "hard spheres: Φ above close packing",
            vec![],
            hs("100", "0.8", "1"),
        ),
        c(cli, "hard spheres: one grain", vec![], hs("1", "0.3", "1")),
        c(
            cli,
            "hard spheres: negative collisions per grain",
            vec![],
            hs("100", "0.3", "-1"),
        ),
        c(
            cli,
            "hard spheres: cell smaller than two diameters",
            vec![],
            hs("5", "0.5", "1"),
        ),
        c(
            cli,
            "cycle: negative P_max",
            vec![good_ckpt()],
            cycle(&["--p-max=-1"]),
        ),
        c(
            cli,
            "cycle: unknown moduli schedule",
            vec![good_ckpt()],
            cycle(&["--moduli", "sometimes"]),
        ),
        c(
            cli,
            "cycle: zero unloading inertia cap",
            vec![good_ckpt()],
            cycle(&["--unloading-max-inertia", "0"]),
        ),
        c(
            cli,
            "step: zero steps",
            vec![good_ckpt()],
            step(&["--steps", "0"]),
        ),
        c(
            cli,
            "step: zero threads",
            vec![good_ckpt()],
            step(&["--steps", "5", "--threads", "0"]),
        ),
        c(
            cli,
            "step: negative time step",
            vec![good_ckpt()],
            step(&["--steps", "5", "--dt=-1e-6"]),
        ),
        c(
            cli,
            "step: unknown lever arm",
            vec![good_ckpt()],
            step(&["--steps", "5", "--lever-arm", "R"]),
        ),
        c(
            cli,
            "step: sort interval 0",
            vec![good_ckpt()],
            step(&["--steps", "5", "--sort-every", "0"]),
        ),
        c(
            cli,
            "export: unknown format",
            vec![good_ckpt()],
            vec![
                "export",
                "$DIR/a.ckpt",
                "--format",
                "pdb",
                "--out",
                "$DIR/a.pdb",
            ],
        ),
        c(
            cli,
            "export: two states to a one-state format",
            vec![good_ckpt()],
            vec![
                "export",
                "$DIR/a.ckpt",
                "$DIR/a.ckpt",
                "--format",
                "lammps-data",
                "--out",
                "$DIR/a.data",
            ],
        ),
        c(
            cli,
            "export: a vtp series not named .pvd",
            vec![good_ckpt()],
            vec![
                "export",
                "$DIR/a.ckpt",
                "$DIR/a.ckpt",
                "--format",
                "vtp",
                "--out",
                "$DIR/a.vtp",
            ],
        ),
        c(
            cli,
            "import: an export-only format",
            vec![("in.vtk", b"# vtk".to_vec())],
            import("vtk", "$DIR/in.vtk"),
        ),
        c(
            cli,
            "import: negative pressure scale",
            vec![("in.xyz", f.xyz.clone().into_bytes())],
            vec![
                "import",
                "$DIR/in.xyz",
                "--format",
                "xyz",
                "--pressure=-1",
                "--out",
                "$DIR/out.ckpt",
            ],
        ),
        // Checkpoints.
        c(
            ck,
            "not a checkpoint",
            vec![("a.ckpt", b"hello world".to_vec())],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(ck, "missing file", vec![], vec!["inspect", "$DIR/a.ckpt"]),
        c(
            ck,
            "truncated header",
            vec![("a.ckpt", good[..20].to_vec())],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "truncated payload",
            vec![("a.ckpt", good[..good.len() - 10].to_vec())],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "one bit flipped",
            vec![("a.ckpt", flipped)],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "older format version",
            vec![("a.ckpt", older)],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "newer format version",
            vec![("a.ckpt", newer)],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "position 1e308 (hash intact)",
            vec![(
                "a.ckpt",
                ckpt_with(f, |c| c.state.grains.positions[3].y = 1e308),
            )],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "NaN velocity (hash intact)",
            vec![(
                "a.ckpt",
                ckpt_with(f, |c| c.state.grains.velocities[0].x = f64::NAN),
            )],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "velocity faster than light (hash intact)",
            vec![(
                "a.ckpt",
                ckpt_with(f, |c| c.state.grains.velocities[5].z = -1e300),
            )],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "negative radius (hash intact)",
            vec![("a.ckpt", ckpt_with(f, |c| c.state.grains.radii[2] = -5e-4))],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "infinite cell (hash intact)",
            vec![(
                "a.ckpt",
                ckpt_with(f, |c| c.state.cell.lengths.x = f64::INFINITY),
            )],
            vec!["inspect", "$DIR/a.ckpt"],
        ),
        c(
            ck,
            "no protocol metadata (cycle)",
            vec![("a.ckpt", no_meta)],
            cycle(&[]),
        ),
        // Imported files.
        c(
            imp,
            "LAMMPS data: position 1e308",
            data(set_field(&f.data, data_atom, 4, "1e308")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: NaN image flag",
            data(edit_line(&f.data, data_atom, |l| format!("{l} nan 0 0"))),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: velocity 1e308",
            data(set_field(&f.data, data_vel, 2, "1e308")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: NaN spin",
            data(set_field(&f.data, data_vel, 5, "nan")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: negative diameter",
            data(set_field(&f.data, data_atom, 2, "-1e-3")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: diameter larger than the box",
            data(set_field(&f.data, data_atom, 2, "5e-3")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: duplicate atom id",
            data(set_field(&f.data, data_atom + 1, 0, "1")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: more atoms announced than given",
            data(f.data.replacen("64 atoms", "65 atoms", 1).into_bytes()),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: huge atom count",
            data(
                f.data
                    .replacen("64 atoms", &format!("{huge} atoms"), 1)
                    .into_bytes(),
            ),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: tilted box",
            data(
                f.data
                    .replacen("1 atom types\n", "1 atom types\n0 0 0 xy xz yz\n", 1)
                    .into_bytes(),
            ),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: other atom style",
            data(
                f.data
                    .replacen("Atoms # sphere", "Atoms # full", 1)
                    .into_bytes(),
            ),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: mixed densities",
            data(set_field(&f.data, data_atom, 3, "7800")),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS data: negative box",
            data(
                f.data
                    .replacen("0e0 3.88e-3 xlo xhi", "0e0 -3.88e-3 xlo xhi", 1)
                    .into_bytes(),
            ),
            imp_data.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: grain three box lengths outside",
            dump(set_field(&f.dump, dump_atom, 4, "1.2e-2")),
            imp_dump.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: NaN radius",
            dump(set_field(&f.dump, dump_atom, 2, "nan")),
            imp_dump.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: duplicate atom id",
            dump(set_field(&f.dump, dump_atom + 1, 0, "1")),
            imp_dump.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: huge atom count",
            dump(
                f.dump
                    .replacen("ATOMS\n64\n", &format!("ATOMS\n{huge}\n"), 1)
                    .into_bytes(),
            ),
            imp_dump.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: non-periodic boundary",
            dump(
                f.dump
                    .replacen("BOUNDS pp pp pp", "BOUNDS pp ff pp", 1)
                    .into_bytes(),
            ),
            imp_dump.clone(),
        ),
        c(
            imp,
            "LAMMPS dump: no radius column",
            dump(f.dump.replacen(" radius ", " diameter ", 1).into_bytes()),
            imp_dump.clone(),
        ),
        c(
            imp,
            "XYZ: huge grain count",
            xyzf(f.xyz.replacen("64\n", &format!("{huge}\n"), 1).into_bytes()),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: tilted lattice",
            xyzf(f.xyz.replacen(" 0 0 0 ", " 0 1e-4 0 ", 1).into_bytes()),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: not periodic",
            xyzf(
                f.xyz
                    .replacen("pbc=\"T T T\"", "pbc=\"T F T\"", 1)
                    .into_bytes(),
            ),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: a column missing",
            xyzf(edit_line(&f.xyz, xyz_atom + 4, |l| {
                l.rsplit_once(' ').unwrap().0.to_string()
            })),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: duplicate atom id",
            xyzf(set_field(&f.xyz, xyz_atom + 1, 11, "1")),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: spin 1e300",
            xyzf(set_field(&f.xyz, xyz_atom, 9, "1e300")),
            imp_xyz.clone(),
        ),
        c(
            imp,
            "XYZ: binary junk",
            xyzf(b"64\nLattice=\"1 0 0 0 1 0 0 0 1\"\n\xff\xfe\x00\x01".to_vec()),
            imp_xyz.clone(),
        ),
        c(imp, "XYZ: empty file", xyzf(Vec::new()), imp_xyz.clone()),
        c(
            imp,
            "XYZ: box too small for the contact cutoff",
            xyzf(f.xyz.replace("3.88e-3", "1.8e-3").into_bytes()),
            imp_xyz.clone(),
        ),
    ]
    .into_iter()
    .chain(record_cases::record_cases(f))
    .collect()
}

fn run(args: &[String]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_granpack"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every file under `dir` with its content (the lock file aside: a run takes the lock of an
/// existing job directory before it reads the job's records, and the file stays).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.insert(p.clone(), Vec::new());
                stack.push(p);
            } else if p.file_name().is_none_or(|n| n != granpack_io::LOCK_FILE) {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The first error line of stderr (clap adds usage lines after its own).
fn message(stderr: &str) -> Option<&str> {
    stderr
        .lines()
        .find(|l| l.starts_with("granpack: error:") || l.starts_with("error:"))
}

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

#[test]
fn every_refused_input_exits_2_leaves_nothing_and_matches_the_table() {
    let f = fixtures();
    let mut cases = cases(&f);
    cases.extend(scene_cases::scene_cases());
    assert!(cases.len() >= 40, "{} cases", cases.len());
    let root = tempfile::tempdir().unwrap();
    let mut rows: Vec<(String, String, String, String)> = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let dir = root.path().join(format!("case{k:02}"));
        std::fs::create_dir_all(&dir).unwrap();
        let d = dir.display().to_string();
        for (name, bytes) in &case.files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            match std::str::from_utf8(bytes) {
                Ok(text) if text.contains("$DIR") => std::fs::write(p, text.replace("$DIR", &d)),
                _ => std::fs::write(p, bytes),
            }
            .unwrap();
        }
        let args: Vec<String> = case.args.iter().map(|a| a.replace("$DIR", &d)).collect();
        let before = snapshot(&dir);
        let (code, stderr) = run(&args);
        let label = format!("case {k} ({}: {})", case.kind, case.what);
        assert_eq!(code, 2, "{label}: exit {code}\n{stderr}");
        assert!(!stderr.contains("panicked"), "{label}: {stderr}");
        let msg = message(&stderr).unwrap_or_else(|| panic!("{label}: no error line in {stderr}"));
        let after = snapshot(&dir);
        let changed: Vec<_> = after
            .iter()
            .filter(|(p, b)| before.get(*p) != Some(b))
            .map(|(p, _)| p)
            .chain(before.keys().filter(|p| !after.contains_key(*p)))
            .collect();
        assert!(
            changed.is_empty(),
            "{label}: output left behind: {changed:?}\n{stderr}"
        );
        rows.push((
            case.kind.to_string(),
            case.what.to_string(),
            format!("granpack {}", case.args.join(" ")),
            msg.replace(&d, "$DIR"),
        ));
    }
    let mut md = String::from(
        "# Refused inputs\n\n\
         Generated by `crates/granpack-cli/tests/robust_refused.rs` from its cases, each run on the \
         real `granpack` binary: every input below exits with status 2, prints the message shown \
         (the first error line; `$DIR` is the case's directory, where the bad file was written) \
         and leaves its directory exactly as it was — no output file, no temporary file (the lock \
         file `granpack.lock` that a run takes in an existing job directory stays). The test fails \
         when a message changes; `GRANPACK_BLESS=1 cargo test -p granpack-cli --test robust_refused` \
         rewrites this file.\n\n\
         Faults of the machine are tested apart, since their messages depend on the system: a \
         read-only output directory and a second run into a busy one \
         (`crates/granpack-cli/tests/faults_cli.rs` for the single-job commands, \
         `xtask/tests/resume.rs` for an ensemble: refused before it reads or writes anything, \
         exit 2, naming the first's pid), a full disk during a checkpoint write, SIGKILL \
         during checkpoint writes, a checkpoint of another format version \
         (`crates/granpack-io/tests/faults.rs`); random and mutated files for every reader in \
         `crates/granpack-io/tests/fuzz.rs` and `cargo xtask fuzz`.\n",
    );
    let mut section = "";
    let mut n = 0;
    for (kind, what, cmd, msg) in &rows {
        if kind != section {
            section = kind;
            md.push_str(&format!(
                "\n## {}{}\n\n| # | input | command | message |\n|---:|---|---|---|\n",
                kind[..1].to_uppercase(),
                &kind[1..]
            ));
        }
        n += 1;
        md.push_str(&format!(
            "| {n} | {} | `{}` | {} |\n",
            md_escape(what),
            md_escape(cmd),
            md_escape(msg)
        ));
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/refused-inputs.md");
    if std::env::var_os("GRANPACK_BLESS").is_some() {
        std::fs::write(&path, &md).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == md,
        "docs/refused-inputs.md is stale; rerun with GRANPACK_BLESS=1. Generated:\n{md}"
    );
}
