//! The scene-file cases of the table of refused inputs: `granpack run SCENE.toml` and
//! `granpack plan SCENE.toml` on files that cannot be used. Each starts from a valid scene (a
//! short quick run into `$DIR/out`) and breaks one thing; the output directory must not appear.

use super::Case;

/// A valid scene with `body` appended (later keys of a table are written in `body`'s own
/// `[section]` headers, so each case states the one thing it breaks).
fn scene(head: &str, body: &str) -> Vec<(&'static str, Vec<u8>)> {
    vec![("s.toml", format!("{head}{body}").into_bytes())]
}

const V1: &str = "version = 1\npreset = \"quick\"\ngrains = 60\nsamples = 1\n";

pub fn scene_cases() -> Vec<Case> {
    let kind = "scene file";
    let run = vec!["run", "$DIR/s.toml", "--out", "$DIR/out"];
    let c = |what, files, args: &Vec<&'static str>| Case {
        kind,
        what,
        files,
        args: args.clone(),
    };
    vec![
        c(
            "TOML syntax error",
            scene(V1, "[cycle\np_max = 1e6\n"),
            &run,
        ),
        c("no version key", scene("preset = \"quick\"\n", ""), &run),
        c("a newer format version", scene("version = 2\n", ""), &run),
        c(
            "version not an integer",
            scene("version = \"one\"\n", ""),
            &run,
        ),
        c("unknown top-level key", scene(V1, "grians = 400\n"), &run),
        c(
            "misspelt key in a section",
            scene(V1, "[cycle]\nmax_inertai = 1e-4\n"),
            &run,
        ),
        c(
            "unknown section",
            scene(V1, "[solver]\ntolerance = 1e-6\n"),
            &run,
        ),
        c(
            "unknown preset",
            scene("version = 1\npreset = \"fast\"\n", ""),
            &run,
        ),
        c(
            "unknown protocol",
            scene(
                "version = 1\npreset = \"quick\"\nprotocols = [\"A\", \"E\"]\n",
                "",
            ),
            &run,
        ),
        c(
            "a protocol twice",
            scene(
                "version = 1\npreset = \"quick\"\nprotocols = [\"D\", \"D\"]\n",
                "",
            ),
            &run,
        ),
        c(
            "grains a string",
            scene("version = 1\npreset = \"quick\"\ngrains = \"many\"\n", ""),
            &run,
        ),
        c(
            "too few grains",
            scene("version = 1\npreset = \"quick\"\ngrains = 10\n", ""),
            &run,
        ),
        c(
            "zero samples",
            scene("version = 1\npreset = \"quick\"\nsamples = 0\n", ""),
            &run,
        ),
        c("zero threads", scene(V1, "threads = 0\n"), &run),
        c(
            "Poisson ratio 0.7",
            scene(V1, "[material]\npoisson_ratio = 0.7\n"),
            &run,
        ),
        c(
            "negative friction",
            scene(V1, "[material]\nfriction = -0.3\n"),
            &run,
        ),
        c(
            "gas packing fraction above 0.7",
            scene(V1, "[assembly]\ngas_packing_fraction = 0.8\n"),
            &run,
        ),
        c(
            "p_max below p_min",
            scene(V1, "[cycle]\np_min = 1e5\np_max = 1e4\n"),
            &run,
        ),
        c(
            "unknown moduli schedule",
            scene(V1, "[cycle]\nmoduli = \"sometimes\"\n"),
            &run,
        ),
        c(
            "unknown rate cap",
            scene(V1, "[cycle]\nrate_cap = \"adaptive\"\n"),
            &run,
        ),
        c(
            "unknown output",
            scene(V1, "[outputs]\nwrite = [\"table\", \"movie\"]\n"),
            &run,
        ),
        c(
            "not UTF-8",
            vec![("s.toml", b"version = 1\n# \xff\xfe\n".to_vec())],
            &run,
        ),
        c("empty file", scene("", ""), &run),
        c(
            "plan: unknown key",
            scene(V1, "seeed = 3\n"),
            &vec!["plan", "$DIR/s.toml", "--out", "$DIR/out"],
        ),
        c(
            "flag overriding a valid file with a bad value",
            scene(V1, ""),
            &vec!["run", "$DIR/s.toml", "--grains", "10", "--out", "$DIR/out"],
        ),
    ]
}
