//! `granpack assemble --relaxation`: a bad value is refused with the field's name and the
//! allowed values, exit status 2, and nothing written.

use std::process::Command;

#[test]
fn a_bad_relaxation_exits_2_naming_the_field_and_the_values() {
    let dir = std::env::temp_dir().join(format!("granpack-relaxation-flag-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_granpack"))
        .args([
            "assemble",
            "--protocol",
            "A",
            "--grains",
            "50",
            "--relaxation",
            "quick",
        ])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("frictionless_relaxation"), "{stderr}");
    assert!(stderr.contains("damped, fire"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!dir.exists());
}
