//! The scene reader as a target of the readers' fuzz harness (`granpack_io::fuzz`): the
//! templates of both presets and a minimal file, mutated, must be read or refused with
//! `file:line:column` or the field — never a panic, a hang or an unbounded allocation.

use crate::{Preset, Scene};
use granpack_io::fuzz::{INPUT, Kind, Target};
use std::sync::Arc;

/// The scene files' target (`scene.toml`).
pub fn target() -> Target {
    let valid = vec![
        Scene::preset(Preset::Paper).to_toml().into_bytes(),
        Scene::preset(Preset::Quick).to_toml().into_bytes(),
        b"version = 1\npreset = \"quick\"\n[cycle]\np_max = 1e6\n".to_vec(),
    ];
    Target {
        name: "scene.toml",
        valid,
        kind: Kind::Toml,
        read: Arc::new(|b: &[u8]| {
            Scene::from_bytes(b, INPUT)
                .map(drop)
                .map_err(|e| e.to_string())
        }),
    }
}
