//! Fuzz-style test of the scene reader: arbitrary bytes and random mutations (truncation, bit
//! flips, swapped fields and lines, NaN, inf, 1e308, huge counts, deleted or duplicated lines)
//! of the presets' templates must be read or refused with `file:line:column` or the field —
//! never a panic, a hang or an unbounded allocation. `cargo xtask fuzz` runs it longer.

use granpack_io::fuzz::{self, CountingAlloc};
use std::time::Duration;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn mutated_scene_files_are_read_or_refused_with_a_place() {
    let t = granpack_scene::fuzz::target();
    for v in &t.valid {
        (t.read)(v).unwrap_or_else(|e| panic!("a valid scene is refused: {e}"));
    }
    let targets = [t];
    let r = fuzz::run(
        &targets,
        7,
        3000,
        None,
        Duration::from_secs(20),
        &mut |_| {},
    );
    assert!(r.tracked_allocations, "the counting allocator is installed");
    for f in &r.failures {
        eprintln!("FAILED {f}");
    }
    assert!(r.ok(), "{} of 3000 cases failed", r.failures.len());
    let s = &r.targets[0].1;
    // The mutations reach both outcomes: some files are still scenes, most are refused.
    assert!(
        s.accepted > 0 && s.refused > 1000,
        "{} accepted, {} refused",
        s.accepted,
        s.refused
    );
}

#[test]
fn bytes_that_are_not_utf8_are_refused_at_their_place() {
    let e = granpack_scene::Scene::from_bytes(b"version = 1\n# caf\xe9\n", "s.toml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "s.toml:2:6: not UTF-8 text (a scene file is TOML)"
    );
}
