//! `granpack plan SCENE.toml`: a scene file plans the same ensemble as the equivalent flags,
//! the flags override the file, and a bad file is refused before anything is written.

use std::path::Path;
use std::process::Command;

fn granpack(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granpack"))
        .args(args)
        .output()
        .expect("running granpack")
}

fn params(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("plan.json")).expect("plan.json");
    let plan: serde_json::Value = serde_json::from_str(&text).unwrap();
    plan["params"].clone()
}

#[test]
fn a_scene_file_plans_the_ensemble_of_the_same_flags_and_flags_override_it() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("small.toml");
    std::fs::write(
        &scene,
        "version = 1\ngrains = 60\nsamples = 2\nprotocols = [\"A\", \"C\"]\nseed = 7\n\n[cycle]\np_max = 1e5\n",
    )
    .unwrap();
    let (from_file, from_flags, overridden) = (
        d.path().join("file"),
        d.path().join("flags"),
        d.path().join("over"),
    );
    let s = scene.to_str().unwrap();
    let out = granpack(&["plan", s, "--out", from_file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = granpack(&[
        "plan",
        "--grains",
        "60",
        "--samples",
        "2",
        "--protocols",
        "A,C",
        "--seed",
        "7",
        "--p-max",
        "1e5",
        "--out",
        from_flags.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(params(&from_file), params(&from_flags));
    assert_eq!(params(&from_file)["assembly"]["grains"], 60);
    assert_eq!(params(&from_file)["samples"], 2);

    let out = granpack(&[
        "plan",
        s,
        "--samples",
        "1",
        "--out",
        overridden.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p = params(&overridden);
    assert_eq!(p["samples"], 1, "the flag overrides the file");
    assert_eq!(
        p["seed"], 7,
        "the file's value stays where no flag is given"
    );
}

#[test]
fn a_bad_scene_file_is_refused_naming_the_line_and_field_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("bad.toml");
    std::fs::write(&scene, "version = 1\ngrains = 60\n[cycle]\np_maxx = 1e5\n").unwrap();
    let out_dir = d.path().join("plan");
    let out = granpack(&[
        "plan",
        scene.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:4:") && err.contains("p_maxx"),
        "{err}"
    );
    assert!(!out_dir.exists(), "nothing written");
}
