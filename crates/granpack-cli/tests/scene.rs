//! `granpack run SCENE.toml` and `granpack config --defaults`: the template is the default
//! scene, a run gives the records of the library's ensemble with the same parameters, flags
//! override the file and the file the defaults (and `scene.toml` says so), bad files exit 2
//! naming the line, the field and the allowed values without creating the output directory,
//! and a run stopped by SIGTERM resumes to the same records.

use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams, Protocol};
use granpack_scene::{Preset, Scene};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn granpack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granpack"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn config_defaults_prints_the_default_scene_of_each_preset() {
    let o = granpack().args(["config", "--defaults"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let t = text(&o.stdout);
    assert_eq!(Scene::from_toml(&t, "paper").unwrap(), Scene::default());
    assert!(t.contains("# grains = 4000"), "{t}");
    let o = granpack()
        .args(["config", "--defaults", "--preset", "quick"])
        .output()
        .unwrap();
    let t = text(&o.stdout);
    let quick = Scene::from_toml(&t, "quick").unwrap();
    assert_eq!(quick, Scene::preset(Preset::Quick));
    assert_eq!((quick.grains(), quick.samples()), (400, 3));
    let o = granpack()
        .args(["config", "--defaults", "--preset", "huge"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("paper or quick"),
        "{}",
        text(&o.stderr)
    );
}

/// A tiny scene: N = 60, one sample of D, the cycle 1e4 → 3.16e4 → 1e4 (3 states). The file
/// says seed 4; the command line says 5.
const SCENE: &str = r#"version = 1
protocols = ["D"]
grains = 60
samples = 1
seed = 4
threads = 1

[cycle]
p_max = 31622.776601683792

[outputs]
write = ["records"]
"#;

fn start(scene: &Path, out: &Path) -> std::process::Child {
    granpack()
        .arg("run")
        .arg(scene)
        .args(["--seed", "5", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(scene: &Path, out: &Path) -> Output {
    let o = start(scene, out).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    o
}

/// records.json without the wall-clock lines (the only thing two runs may differ in).
fn records(out: &Path) -> String {
    std::fs::read_to_string(out.join("records.json"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall_seconds"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn run_gives_the_library_records_follows_precedence_and_resumes_after_sigterm() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("tiny.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let full = tmp.path().join("full");
    let t = Instant::now();
    finish(&scene, &full);
    let wall = t.elapsed().as_secs_f64();

    // The records are the library ensemble's with the parameters written out as
    // `cargo xtask paper-figures --grains 60 --samples 1 --protocols D --seed 5 --p-max …`
    // built them before the scene existed.
    let params = EnsembleParams {
        protocols: vec![Protocol::D],
        samples: 1,
        seed: 5,
        assembly: AssemblyParams {
            grains: 60,
            seed: 5,
            ..AssemblyParams::default()
        },
        cycle: Some(CycleParams {
            p_max: 31622.776601683792,
            ..CycleParams::default()
        }),
    };
    let lib = tmp.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    let results = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| granpack_protocol::run_ensemble(&params, &|_| {}))
        .unwrap();
    granpack_io::write_json(&lib.join("records.json"), &results).unwrap();
    assert!(records(&full).contains("\"protocol\": \"D\""));
    assert!(
        records(&full) == records(&lib),
        "granpack run vs the library"
    );

    // Precedence in the written scene: the flag's seed, the file's N, the default p_min; only
    // the asked-for files besides run.json and scene.toml.
    let written = Scene::from_path(full.join("scene.toml")).unwrap();
    assert_eq!(written.seed, 5);
    assert_eq!(written.grains, Some(60));
    assert_eq!(written.cycle.p_min, 1e4);
    assert_eq!(written.outputs.directory, full);
    assert_eq!(written.ensemble_params(), params);
    let toml = std::fs::read_to_string(full.join("scene.toml")).unwrap();
    assert!(
        toml.contains("\nseed = 5\n") && toml.contains("\ngrains = 60\n"),
        "{toml}"
    );
    assert!(!full.join("REPORT.md").exists() && full.join("run.json").exists());

    // SIGTERM half way: the running job checkpoints, exit 143; the same command resumes.
    let termed = tmp.path().join("termed");
    let child = start(&scene, &termed);
    std::thread::sleep(Duration::from_secs_f64(0.5 * wall));
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(
        err.contains("interrupted by SIGTERM") && err.contains("granpack run"),
        "{err}"
    );
    assert!(termed.join("scene.toml").exists(), "written at the start");
    finish(&scene, &termed);
    assert!(
        records(&full) == records(&termed),
        "records differ after SIGTERM + rerun"
    );

    // Another N into the same directory: refused (exit 2), its scene.toml not written.
    let o = granpack()
        .arg("run")
        .arg(&scene)
        .args(["--seed", "5", "--grains", "70", "--out"])
        .arg(&termed)
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("assembly.grains"), "{err}");
    let kept = Scene::from_path(termed.join("scene.toml")).unwrap();
    assert_eq!(kept.grains, Some(60));
}

#[test]
fn bad_scenes_exit_2_with_line_field_and_allowed_values_and_create_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("never");
    let cases: &[(&str, &[&str], &[&str])] = &[
        (
            "version = 1\n[cycle]\np_max = 1e5\nmax_inertai = 1e-4\n",
            &[],
            &[
                "bad.toml:4:1",
                "cycle.max_inertai",
                "unknown field",
                "`max_inertia`",
            ],
        ),
        (
            "version = 1\nsamples = \"two\"\n",
            &[],
            &["bad.toml:2:", "samples", "expected"],
        ),
        (
            "version = 1\n[material]\npoisson_ratio = 0.7\n",
            &[],
            &["bad.toml:3:", "material.poisson_ratio", "(-1, 0.5)"],
        ),
        (
            "version = 1\n[cycle]\nmoduli = \"sometimes\"\n",
            &[],
            &[
                "bad.toml:3:",
                "cycle.moduli",
                "`never`, `ascending`, `always`",
            ],
        ),
        (
            "grains = 100\n",
            &[],
            &["bad.toml", "version", "allowed: 1"],
        ),
        (
            "version = 2\n",
            &[],
            &["bad.toml:1:", "version = 2", "allowed: 1", "newer granpack"],
        ),
        (
            "version = 1\ngrains = 100\n",
            &["--grains", "10"],
            &["command line", "grains", "[60, "],
        ),
        (
            "version = 1\n",
            &["--p-max", "1"],
            &["command line", "cycle.p_max", "allowed range"],
        ),
    ];
    for (file, flags, wanted) in cases {
        let scene = tmp.path().join("bad.toml");
        std::fs::write(&scene, file).unwrap();
        let o = granpack()
            .current_dir(tmp.path())
            .args(["run", "bad.toml", "--out"])
            .arg(&out)
            .args(*flags)
            .output()
            .unwrap();
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        for w in *wanted {
            assert!(err.contains(w), "{file} {flags:?}: `{w}` not in: {err}");
        }
        assert!(!out.exists(), "{file}: the output directory was created");
    }
    let o = granpack()
        .args(["run", "/no/such/scene.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("/no/such/scene.toml"));
}
