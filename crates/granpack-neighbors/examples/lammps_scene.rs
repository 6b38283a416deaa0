//! Write the rebuild bench's scene (jittered FCC, Φ = 0.64, shuffled indices) as a LAMMPS data
//! file (`atom_style sphere`, SI units), to time LAMMPS's neighbour build on the same grains:
//!
//! ```text
//! cargo run --release -p granpack-neighbors --example lammps_scene -- 10 /tmp/fcc4000.data
//! lmp -in crates/granpack-neighbors/examples/lammps_neigh.in -var data /tmp/fcc4000.data
//! ```
//!
//! A third argument `sorted` writes the grains in spatial order (by cells of one diameter,
//! z slowest), as LAMMPS itself keeps them after its periodic atom sort (`atom_modify sort`,
//! every 1000 steps by default): the fair comparison for LAMMPS, whose neighbour build runs in
//! atom order; the granpack list bins the grains itself whatever their order.

#[path = "../benches/common/mod.rs"]
mod common;

use std::fmt::Write as _;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let k: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let out = args
        .get(2)
        .cloned()
        .unwrap_or_else(|| format!("fcc{}.data", 4 * k * k * k));
    let (cell, mut positions, radii) = common::fcc(k, 42);
    let l = cell.lengths;
    if args.get(3).map(String::as_str) == Some("sorted") {
        let key = |p: &glam::DVec3| {
            let b = (*p / (2.0 * common::RADIUS)).floor();
            (b.z as i64, b.y as i64, b.x as i64)
        };
        positions.sort_by_key(key);
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "granpack-neighbors rebuild bench scene, N = {}\n",
        positions.len()
    );
    let _ = writeln!(s, "{} atoms\n1 atom types\n", positions.len());
    let _ = writeln!(s, "0 {:.17e} xlo xhi", l.x);
    let _ = writeln!(s, "0 {:.17e} ylo yhi", l.y);
    let _ = writeln!(s, "0 {:.17e} zlo zhi\n", l.z);
    let _ = writeln!(s, "Atoms # sphere\n");
    for (i, (p, r)) in positions.iter().zip(&radii).enumerate() {
        let _ = writeln!(
            s,
            "{} 1 {:.17e} 2500 {:.17e} {:.17e} {:.17e}",
            i + 1,
            2.0 * r,
            p.x,
            p.y,
            p.z
        );
    }
    std::fs::write(&out, s).expect("write the data file");
    println!("wrote {out}: N = {}, L = {:?} m", positions.len(), l);
}
