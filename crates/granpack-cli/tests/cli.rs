//! The command line as a user meets it: bad input exits with status 2 and names the field,
//! and a small assembly runs end to end.

use std::process::Command;

fn granpack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granpack"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = granpack().args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_inputs_exit_2_and_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["assemble", "--protocol", "E", "--out", o], "protocol"),
        (
            &["assemble", "--protocol", "A", "--grains", "1", "--out", o],
            "grains",
        ),
        (
            &[
                "assemble",
                "--protocol",
                "A",
                "--poisson-ratio",
                "0.7",
                "--out",
                o,
            ],
            "poisson_ratio",
        ),
        (
            &[
                "assemble",
                "--protocol",
                "A",
                "--young-modulus=-5",
                "--out",
                o,
            ],
            "young_modulus",
        ),
        (
            &[
                "assemble",
                "--protocol",
                "D",
                "--pressure",
                "nan",
                "--out",
                o,
            ],
            "pressure",
        ),
        (
            &["assemble", "--protocol", "A", "--grains", "abc", "--out", o],
            "grains",
        ),
        (&["hard-spheres", "--grains", "100", "--phi", "0.8"], "phi"),
        (&["hard-spheres", "--grains", "1", "--phi", "0.3"], "grains"),
        (
            &[
                "hard-spheres",
                "--grains",
                "100",
                "--phi",
                "0.3",
                "--collisions-per-grain",
                "-1",
            ],
            "collisions",
        ),
        (
            &[
                "cycle",
                "--from",
                "nowhere/state.ckpt",
                "--unloading-max-inertia",
                "0",
                "--out",
                o,
            ],
            "unloading_max_inertia",
        ),
        (
            &[
                "step",
                "nowhere/state.ckpt",
                "--steps",
                "5",
                "--lever-arm",
                "R",
                "--out",
                o,
            ],
            "--lever-arm: `R` is not one of consistent, lammps",
        ),
    ];
    for (args, field) in cases {
        let (code, _, err) = run(args);
        assert_eq!(code, 2, "{args:?}: exit {code}, stderr {err}");
        assert!(
            err.contains(field),
            "{args:?}: stderr should name `{field}`: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(
        !out.exists(),
        "no output directory may be created for refused input"
    );
}

#[test]
fn non_empty_output_directory_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("keep.txt"), b"x").unwrap();
    let (code, _, err) = run(&[
        "assemble",
        "--protocol",
        "A",
        "--grains",
        "50",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--force"), "{err}");
}

#[test]
fn damaged_checkpoint_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("state.ckpt");
    std::fs::write(&p, b"GRANPACK\x01\x00\x00\x00garbage").unwrap();
    let (code, _, err) = run(&["inspect", p.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("corrupted"), "{err}");
    let (code, _, err) = run(&["inspect", dir.path().join("missing.ckpt").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn small_assembly_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a");
    let (code, stdout, err) = run(&[
        "assemble",
        "--protocol",
        "A",
        "--grains",
        "80",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("stop=equilibrium"), "{stdout}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("record.json")).unwrap()).unwrap();
    for key in [
        "protocol",
        "grains",
        "seed",
        "pressure_pa",
        "packing_fraction",
        "coordination",
        "backbone_coordination",
        "rattler_fraction",
        "mean_normal_force_n",
        "force_moment_z2",
        "sliding_fraction",
        "stiffness_number",
        "steps",
        "wall_seconds",
        "stop_reason",
    ] {
        assert!(rec.get(key).is_some(), "record.json lacks `{key}`");
    }
    assert_eq!(rec["stop_reason"], "equilibrium");
    let phi = rec["packing_fraction"].as_f64().unwrap();
    assert!(phi > 0.55 && phi < 0.70, "phi {phi}");
    // Inspecting the checkpoint reproduces the record's measurements.
    let (code, text, err) = run(&["inspect", out.join("state.ckpt").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let again: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(again["packing_fraction"], rec["packing_fraction"]);
    assert_eq!(again["backbone_coordination"], rec["backbone_coordination"]);
    // `step --sort`: renumbered and stepped, the same packing (Φ and the contact count).
    let sorted = dir.path().join("sorted.ckpt");
    let (code, text, err) = run(&[
        "step",
        out.join("state.ckpt").to_str().unwrap(),
        "--steps",
        "5",
        "--sort",
        "--out",
        sorted.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let contacts = |t: &str| {
        t.split("contacts=")
            .nth(1)
            .map(|c| c.split(';').next().unwrap().trim().to_string())
    };
    let (code, plain, err) = run(&[
        "step",
        out.join("state.ckpt").to_str().unwrap(),
        "--steps",
        "5",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(contacts(&text), contacts(&plain), "{text} / {plain}");
    let (code, stepped, err) = run(&["inspect", sorted.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let stepped: serde_json::Value = serde_json::from_str(&stepped).unwrap();
    let phi_sorted = stepped["packing_fraction"].as_f64().unwrap();
    assert!(
        (phi_sorted - phi).abs() <= 1e-12 * phi,
        "{phi_sorted} vs {phi}"
    );
    // `step --sort-every K`: the policy is kept in the written state, which still restores.
    let resorting = dir.path().join("resorting.ckpt");
    let (code, _, err) = run(&[
        "step",
        out.join("state.ckpt").to_str().unwrap(),
        "--steps",
        "5",
        "--sort-every",
        "7",
        "--out",
        resorting.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let state = granpack_io::read_checkpoint(&resorting).unwrap().state;
    assert_eq!(
        state.params.spatial_sort,
        granpack_md::SpatialSort::AtRebuild { interval: 7 }
    );
    assert!(granpack_md::Simulation::from_state(state).is_ok());
    // Protocol C from this A state (--from), and refusals of a wrong --from.
    let c = dir.path().join("c");
    let from = out.join("state.ckpt");
    let (code, stdout, err) = run(&[
        "assemble",
        "--protocol",
        "C",
        "--from",
        from.to_str().unwrap(),
        "--seed",
        "3",
        "--out",
        c.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("protocol C") && stdout.contains("stop=equilibrium"),
        "{stdout}"
    );
    let (code, _, err) = run(&[
        "assemble",
        "--protocol",
        "D",
        "--from",
        from.to_str().unwrap(),
        "--out",
        dir.path().join("d").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--from"), "{err}");
    // Several states export as one series; one-state formats refuse a series (status 2).
    let (s1, s2) = (from.to_str().unwrap(), sorted.to_str().unwrap());
    let pvd = dir.path().join("series.pvd");
    let (code, _, err) = run(&[
        "export",
        s1,
        s2,
        "--format",
        "vtp",
        "--out",
        pvd.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("series-00.vtp").exists() && dir.path().join("series-01.vtp").exists());
    let xyz = dir.path().join("series.xyz");
    let (code, _, err) = run(&[
        "export",
        s1,
        s2,
        "--format",
        "xyz",
        "--out",
        xyz.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let frames = std::fs::read_to_string(&xyz)
        .unwrap()
        .matches("Lattice=")
        .count();
    assert_eq!(frames, 2);
    for (format, out) in [
        ("lammps-data", "s.data"),
        ("vtp", "s.vtp"),
        ("pdb", "s.pdb"),
    ] {
        let p = dir.path().join(out);
        let (code, _, err) = run(&[
            "export",
            s1,
            s2,
            "--format",
            format,
            "--out",
            p.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{format}: {err}");
        assert!(!p.exists());
    }
    // No temporary files are left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".tmp"), "left-over {name}");
    }
}

#[test]
fn interrupted_cycle_resumes_at_the_last_finished_state() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let (code, _, err) = run(&[
        "assemble",
        "--protocol",
        "D",
        "--grains",
        "80",
        "--seed",
        "4",
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let from = a.join("state.ckpt");
    let full = dir.path().join("full");
    let args = |out: &std::path::Path| {
        vec![
            "cycle".to_string(),
            "--from".into(),
            from.to_str().unwrap().into(),
            "--p-max".into(),
            "1e5".into(),
            "--moduli".into(),
            "never".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let argv: Vec<String> = args(&full);
    let (code, _, err) = run(&argv.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let journal: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(full.join("cycle.json")).unwrap()).unwrap();
    assert_eq!(
        journal.len(),
        5,
        "1e4 -> 1e5 -> 1e4 in steps of sqrt(10) has 5 states"
    );

    // Simulate an interruption after state 2: keep its checkpoint and the first three records.
    let cut = dir.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    for k in 0..3 {
        let name = format!("state-{k:02}.ckpt");
        std::fs::copy(full.join(&name), cut.join(&name)).unwrap();
    }
    std::fs::write(
        cut.join("cycle.json"),
        serde_json::to_string(&journal[..3]).unwrap(),
    )
    .unwrap();
    let argv: Vec<String> = args(&cut);
    let (code, _, err) = run(&argv.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("resuming the cycle after state 2"), "{err}");
    let resumed: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(cut.join("cycle.json")).unwrap()).unwrap();
    assert_eq!(resumed.len(), 5);
    for (x, y) in journal.iter().zip(&resumed) {
        for key in [
            "packing_fraction",
            "backbone_coordination",
            "measured_pressure_pa",
            "steps",
            "force_moment_z2",
        ] {
            assert_eq!(
                x[key], y[key],
                "state {}: {key} differs after resume",
                x["index"]
            );
        }
    }
    // The final checkpoints are bit-identical.
    assert_eq!(
        std::fs::read(full.join("state-04.ckpt")).unwrap(),
        std::fs::read(cut.join("state-04.ckpt")).unwrap()
    );
}
