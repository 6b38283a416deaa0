//! The job-directory cases of the table of refused inputs: `granpack cycle --from $DIR/a.ckpt
//! --out $DIR/out` resuming from records (job.json, stages.json, cycle.json) that cannot be used.

use super::{Case, Fixtures};
use granpack_io::encode_checkpoint;

pub fn record_cases(f: &Fixtures) -> Vec<Case> {
    let rec = "job directory record";
    let good = encode_checkpoint(&f.ckpt);
    let good_ckpt = || ("a.ckpt", good.clone());
    let cycle = || vec!["cycle", "--from", "$DIR/a.ckpt", "--out", "$DIR/out"];
    let c = |kind, what, files: Vec<(&'static str, Vec<u8>)>, args: Vec<&'static str>| Case {
        kind,
        what,
        files,
        args,
    };
    // The manifest `granpack cycle --from $DIR/a.ckpt --out $DIR/out` writes (default arguments).
    let manifest = || {
        serde_json::to_vec_pretty(&serde_json::json!({
            "format": 1,
            "from": "$DIR/a.ckpt",
            "from_steps": f.ckpt.state.steps,
            "protocol": "A",
            "seed": 1,
            "cycle": granpack_protocol::CycleParams::default(),
        }))
        .unwrap()
    };
    vec![
        c(
            rec,
            "job.json damaged",
            vec![good_ckpt(), ("out/job.json", b"{\"format\": 1,".to_vec())],
            cycle(),
        ),
        c(
            rec,
            "job.json of a run with other arguments",
            vec![
                good_ckpt(),
                (
                    "out/job.json",
                    b"{\"format\": 1, \"cycle\": {\"p_max\": 5e7}}".to_vec(),
                ),
            ],
            cycle(),
        ),
        c(
            rec,
            "job.json not JSON",
            vec![good_ckpt(), ("out/job.json", b"\x00\x01binary".to_vec())],
            cycle(),
        ),
        c(
            rec,
            "stages.json damaged",
            vec![
                good_ckpt(),
                ("out/job.json", manifest()),
                (
                    "out/stages.json",
                    b"[{\"name\": \"x\", \"steps\": -3}]".to_vec(),
                ),
            ],
            cycle(),
        ),
        c(
            rec,
            "cycle.json damaged",
            vec![
                good_ckpt(),
                ("out/job.json", manifest()),
                (
                    "out/cycle.json",
                    b"[{\"index\": 0, \"branch\": \"Sideways\"}]".to_vec(),
                ),
            ],
            cycle(),
        ),
    ]
}
