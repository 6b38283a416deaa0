//! Extended XYZ (OVITO, ASE): line 1 the grain count, line 2
//! `Lattice="L1 0 0 0 L2 0 0 0 L3" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3:omega:R:3:id:I:1 pbc="T T T"`,
//! then one line per grain `X x y z R vx vy vz wx wy wz id` (SI units; `id` the grain's label,
//! 1-based, OVITO's `Particle Identifier`, ASE's `arrays["id"]`). The species is `X`, the
//! dummy-atom symbol: ASE needs a chemical symbol (`G` raised `KeyError`; `X` is atomic number 0)
//! and OVITO takes any name as a particle type. ASE keeps `radius`, `velo` and `omega` in
//! `atoms.arrays` (its `get_velocities()` derives from momenta, not from `velo`); OVITO maps them
//! to `Radius`, `Velocity` and `Angular Velocity`. Several states concatenate as frames
//! (`export_series`), read by both as a trajectory. The reader takes the first
//! frame, finds the properties by name (`pos` and `radius` required, `velo`, `omega` and `id`
//! optional: without `id` the grains are labelled in the file's order), and refuses a
//! non-diagonal lattice or a `pbc` other than `T T T`.

use crate::IoError;
use crate::exchange::{Particles, at_line, atom_id, bad, file_id, finish, num};
use glam::DVec3;
use granpack_core::Cell;
use std::fmt::Write;
use std::path::Path;

/// Text of an extended XYZ frame.
pub fn write_xyz(p: &Particles) -> String {
    let mut s = String::with_capacity(200 * p.len() + 256);
    let l = p.cell.lengths;
    let _ = writeln!(
        s,
        "{}\nLattice=\"{:e} 0 0 0 {:e} 0 0 0 {:e}\" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3:omega:R:3:id:I:1 pbc=\"T T T\" Origin=\"0 0 0\"",
        p.len(),
        l.x,
        l.y,
        l.z
    );
    for i in 0..p.len() {
        let (r, v, w) = (p.positions[i], p.velocities[i], p.spins[i]);
        let _ = writeln!(
            s,
            "X {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {}",
            r.x,
            r.y,
            r.z,
            p.radii[i],
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
            file_id(p.ids[i])
        );
    }
    s
}

/// `key=value` pairs of an extended XYZ comment line (values may be double-quoted).
fn key_values(line: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut rest = line.trim();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("`{rest}` is not key=value"))?;
        let key = rest[..eq].trim().to_string();
        rest = &rest[eq + 1..];
        let value;
        if let Some(r) = rest.strip_prefix('"') {
            let end = r
                .find('"')
                .ok_or_else(|| format!("unterminated quote after `{key}=`"))?;
            value = r[..end].to_string();
            rest = r[end + 1..].trim_start();
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            value = rest[..end].to_string();
            rest = rest[end..].trim_start();
        }
        out.push((key.to_lowercase(), value));
    }
    Ok(out)
}

/// Parse the first frame of an extended XYZ file; `path` labels errors.
pub fn parse_xyz(text: &str, path: &Path) -> Result<Particles, IoError> {
    let lines: Vec<&str> = text.lines().collect();
    let n: usize = lines
        .first()
        .and_then(|l| l.trim().parse().ok())
        .ok_or_else(|| at_line(path, 1, "expected the number of grains"))?;
    let header = lines
        .get(1)
        .ok_or_else(|| bad(path, "no comment line (line 2)"))?;
    let kv = key_values(header).map_err(|e| at_line(path, 2, e))?;
    let find = |k: &str| kv.iter().find(|(key, _)| key == k).map(|(_, v)| v.as_str());
    let lattice = find("lattice")
        .ok_or_else(|| at_line(path, 2, "no Lattice=\"...\" (a periodic cell is required)"))?;
    let lat: Vec<f64> = lattice
        .split_whitespace()
        .map(|t| num(t, "Lattice", path, 2))
        .collect::<Result<_, _>>()?;
    if lat.len() != 9 {
        return Err(at_line(
            path,
            2,
            format!("Lattice has {} numbers, expected 9", lat.len()),
        ));
    }
    if [1, 2, 3, 5, 6, 7].iter().any(|&k| lat[k] != 0.0) {
        return Err(at_line(
            path,
            2,
            "non-diagonal Lattice (tilted cell): granpack's cell is orthorhombic",
        ));
    }
    match find("pbc") {
        Some(p) if p.split_whitespace().collect::<Vec<_>>() == ["T", "T", "T"] => {}
        Some(p) => {
            return Err(at_line(
                path,
                2,
                format!("pbc=\"{p}\": granpack's cell is periodic in all three directions (T T T)"),
            ));
        }
        None => {} // a Lattice alone means periodic in ASE's convention
    }
    let origin = match find("origin") {
        Some(o) => {
            let v: Vec<f64> = o
                .split_whitespace()
                .map(|t| num(t, "Origin", path, 2))
                .collect::<Result<_, _>>()?;
            if v.len() != 3 {
                return Err(at_line(path, 2, "Origin must have 3 numbers"));
            }
            DVec3::new(v[0], v[1], v[2])
        }
        None => DVec3::ZERO,
    };
    let props = find("properties").unwrap_or("species:S:1:pos:R:3");
    let parts: Vec<&str> = props.split(':').collect();
    if !parts.len().is_multiple_of(3) {
        return Err(at_line(
            path,
            2,
            format!("Properties=`{props}` is not name:type:count triples"),
        ));
    }
    let mut columns = std::collections::HashMap::new();
    let mut ncol = 0;
    for t in parts.chunks(3) {
        let count: usize = t[2].parse().map_err(|_| {
            at_line(
                path,
                2,
                format!("Properties: count `{}` is not an integer", t[2]),
            )
        })?;
        columns.insert(t[0].to_lowercase(), (ncol, count, t[1]));
        ncol += count;
    }
    let col = |name: &str, count: usize| -> Result<Option<usize>, IoError> {
        match columns.get(name) {
            Some(&(c, k, ty)) if k == count && ty == "R" => Ok(Some(c)),
            Some(_) => Err(at_line(
                path,
                2,
                format!("property `{name}` must be R:{count}"),
            )),
            None => Ok(None),
        }
    };
    let cpos = col("pos", 3)?.ok_or_else(|| at_line(path, 2, "no `pos` property"))?;
    let crad = col("radius", 1)?.ok_or_else(|| at_line(path, 2, "no `radius` property"))?;
    let cvel = match col("velo", 3)? {
        Some(c) => Some(c),
        None => col("velocities", 3)?,
    };
    let comega = col("omega", 3)?;
    let cid = match columns.get("id") {
        Some(&(c, 1, "I")) => Some(c),
        Some(_) => return Err(at_line(path, 2, "property `id` must be I:1")),
        None => None,
    };
    // Check the announced count against the file before allocating for it.
    if n > lines.len() - 2 {
        return Err(at_line(
            path,
            1,
            format!(
                "{n} grains announced, but the file has only {} lines after the comment line",
                lines.len() - 2
            ),
        ));
    }
    let mut p = Particles {
        cell: Cell::new(DVec3::new(lat[0], lat[4], lat[8])),
        positions: Vec::with_capacity(n),
        radii: Vec::with_capacity(n),
        velocities: Vec::with_capacity(n),
        spins: Vec::with_capacity(n),
        densities: None,
        ids: Vec::with_capacity(n),
    };
    let mut at = Vec::with_capacity(n);
    for k in 2..2 + n {
        let ln = k + 1;
        at.push((ln, ln));
        let line = lines[k];
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() != ncol {
            return Err(at_line(
                path,
                ln,
                format!("expected {ncol} columns, found {}", t.len()),
            ));
        }
        let v3 = |c: Option<usize>, name: &str| -> Result<DVec3, IoError> {
            match c {
                Some(c) => Ok(DVec3::new(
                    num(t[c], name, path, ln)?,
                    num(t[c + 1], name, path, ln)?,
                    num(t[c + 2], name, path, ln)?,
                )),
                None => Ok(DVec3::ZERO),
            }
        };
        p.positions.push(v3(Some(cpos), "pos")? - origin);
        p.radii.push(num(t[crad], "radius", path, ln)?);
        p.velocities.push(v3(cvel, "velo")?);
        p.spins.push(v3(comega, "omega")?);
        p.ids.push(match cid {
            Some(c) => atom_id(t[c], path, ln)?,
            None => (k - 2) as u32,
        });
    }
    finish(p, &at, path)
}
