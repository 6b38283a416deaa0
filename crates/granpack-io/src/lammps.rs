//! LAMMPS exchange files.
//!
//! * **Data file**, `atom_style sphere` (`read_data`): header with the atom count, one atom
//!   type and the box `0 L xlo xhi` …; `Atoms # sphere` lines `id type diameter density x y z`
//!   (LAMMPS's mass is `density · π d³/6`); `Velocities` lines `id vx vy vz wx wy wz`.
//!   A data file says nothing of the boundary style: the reader assumes periodic boundaries
//!   (`boundary p p p` in the LAMMPS input) and wraps positions into the box, ignoring image
//!   flags. A tilted box (`xy xz yz`) is refused: granpack's cell is orthorhombic.
//! * **Dump** (`dump custom … id type radius x y z vx vy vz omegax omegay omegaz`), one frame,
//!   with `ITEM: BOX BOUNDS pp pp pp`; the reader takes the first frame, finds the columns by
//!   name (`radius` and `x y z` required; `xu/xs` variants are not read), and refuses
//!   non-periodic (`ff`, `ss`, `fs`, `m`) or tilted boxes.
//!
//! * **Dump local** ([`write_dump_local`]): the contacts of a state as `dump local` entries
//!   (atom ids, normal and tangential force, normal, sliding), which OVITO loads as bonds.
//!
//! The atom id is the grain's label plus one (`Grains::ids`, which stays with a grain when the
//! grains are renumbered); the readers keep the rows in the file's order (the `Atoms` section's,
//! the dump frame's) and each grain's id as its label, ids in [1, 2³² − 1], each once.
//!
//! SI units throughout (LAMMPS `units si`).

use crate::IoError;
use crate::exchange::{Particles, at_line, atom_id, bad, file_id, finish, num};
use glam::DVec3;
use granpack_core::Cell;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Text of a LAMMPS data file (`atom_style sphere`) with velocities and angular velocities.
pub fn write_data(p: &Particles) -> String {
    let mut s = String::with_capacity(160 * p.len() + 512);
    let l = p.cell.lengths;
    let _ = writeln!(
        s,
        "LAMMPS data file (atom_style sphere, units si) written by granpack {}\n",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(s, "{} atoms\n1 atom types\n", p.len());
    let _ = writeln!(
        s,
        "0e0 {:e} xlo xhi\n0e0 {:e} ylo yhi\n0e0 {:e} zlo zhi\n",
        l.x, l.y, l.z
    );
    s.push_str("Atoms # sphere\n\n");
    for i in 0..p.len() {
        let r = p.positions[i];
        let rho = p.densities.as_ref().map_or(2500.0, |d| d[i]);
        let _ = writeln!(
            s,
            "{} 1 {:e} {:e} {:e} {:e} {:e}",
            file_id(p.ids[i]),
            2.0 * p.radii[i],
            rho,
            r.x,
            r.y,
            r.z
        );
    }
    s.push_str("\nVelocities\n\n");
    for i in 0..p.len() {
        let (v, w) = (p.velocities[i], p.spins[i]);
        let _ = writeln!(
            s,
            "{} {:e} {:e} {:e} {:e} {:e} {:e}",
            file_id(p.ids[i]),
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    s
}

/// Text of one frame of a LAMMPS text dump (`dump custom`), at time step `timestep`.
pub fn write_dump(p: &Particles, timestep: u64) -> String {
    let mut s = String::with_capacity(200 * p.len() + 256);
    let l = p.cell.lengths;
    let _ = writeln!(
        s,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}",
        p.len()
    );
    let _ = writeln!(
        s,
        "ITEM: BOX BOUNDS pp pp pp\n0e0 {:e}\n0e0 {:e}\n0e0 {:e}",
        l.x, l.y, l.z
    );
    s.push_str("ITEM: ATOMS id type radius x y z vx vy vz omegax omegay omegaz\n");
    for i in 0..p.len() {
        let (r, v, w) = (p.positions[i], p.velocities[i], p.spins[i]);
        let _ = writeln!(
            s,
            "{} 1 {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            file_id(p.ids[i]),
            p.radii[i],
            r.x,
            r.y,
            r.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    s
}

/// Text of one frame of a LAMMPS `dump local`-style file of the contacts of `sim`, at time step
/// `timestep`: `ITEM: NUMBER OF ENTRIES`, the periodic box, then one entry per contact with the
/// columns [`DUMP_LOCAL_COLUMNS`] (`patom1 patom2` are the 1-based atom ids of the dump and data
/// files, as LAMMPS's `compute property/local patom1 patom2`; `fn` the total normal force,
/// `ftx fty ftz` the tangential force, `nx ny nz` the unit normal from atom 1 to atom 2, SI).
/// OVITO reads it as bonds through its Load trajectory modifier on top of a `lammps-dump` file of
/// the same state (docs/interop.md). Export only.
pub fn write_dump_local(sim: &granpack_md::Simulation, timestep: u64) -> String {
    let contacts = sim.contacts();
    let ids = &sim.grains().ids;
    let l = sim.cell().lengths;
    let mut s = String::with_capacity(200 * contacts.len() + 256);
    let _ = writeln!(
        s,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ENTRIES\n{}",
        contacts.len()
    );
    let _ = writeln!(
        s,
        "ITEM: BOX BOUNDS pp pp pp\n0e0 {:e}\n0e0 {:e}\n0e0 {:e}",
        l.x, l.y, l.z
    );
    let _ = writeln!(s, "ITEM: ENTRIES {DUMP_LOCAL_COLUMNS}");
    for (k, c) in contacts.iter().enumerate() {
        let (f, n) = (c.tangential_force, c.normal);
        let _ = writeln!(
            s,
            "{} {} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {}",
            k + 1,
            file_id(ids[c.i]),
            file_id(ids[c.j]),
            c.normal_force,
            f.x,
            f.y,
            f.z,
            n.x,
            n.y,
            n.z,
            u8::from(c.sliding)
        );
    }
    s
}

/// The columns of [`write_dump_local`].
pub const DUMP_LOCAL_COLUMNS: &str = "index patom1 patom2 fn ftx fty ftz nx ny nz sliding";

/// Strip a `#` comment and surrounding blanks.
fn content(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

const SECTIONS: &[&str] = &[
    "Atoms",
    "Velocities",
    "Masses",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bond Coeffs",
    "Angle Coeffs",
    "Dihedral Coeffs",
    "Improper Coeffs",
];

struct AtomRow {
    diameter: f64,
    density: f64,
    position: DVec3,
    line: usize,
}

/// Parse a LAMMPS data file with `atom_style sphere`; `path` labels errors (with line numbers).
pub fn parse_data(text: &str, path: &Path) -> Result<Particles, IoError> {
    let lines: Vec<&str> = text.lines().collect();
    let mut natoms: Option<usize> = None;
    let mut lo = [f64::NAN; 3];
    let mut hi = [f64::NAN; 3];
    // Header: from line 2 until the first section keyword.
    let mut k = 1;
    while k < lines.len() {
        let c = content(lines[k]);
        let ln = k + 1;
        if c.is_empty() {
            k += 1;
            continue;
        }
        if SECTIONS.contains(&c) {
            break;
        }
        let t: Vec<&str> = c.split_whitespace().collect();
        if c.ends_with("xy xz yz") {
            return Err(at_line(
                path,
                ln,
                "tilted (triclinic) box `xy xz yz`: granpack's cell is orthorhombic",
            ));
        } else if c.ends_with(" atoms") && t.len() == 2 {
            natoms = Some(t[0].parse().map_err(|_| {
                at_line(path, ln, format!("atom count `{}` is not an integer", t[0]))
            })?);
        } else if let Some(axis) = ["xlo xhi", "ylo yhi", "zlo zhi"]
            .iter()
            .position(|e| c.ends_with(e))
        {
            if t.len() != 4 {
                return Err(at_line(
                    path,
                    ln,
                    format!(
                        "expected `lo hi {}`",
                        ["xlo xhi", "ylo yhi", "zlo zhi"][axis]
                    ),
                ));
            }
            lo[axis] = num(t[0], "box lo", path, ln)?;
            hi[axis] = num(t[1], "box hi", path, ln)?;
        } else if c.ends_with(" atom types") || c.ends_with(" types") || c.ends_with(" per atom") {
            // Counts of types or topology: the types are not used, topology is refused below.
            if !(c.ends_with(" atom types") || t.first() == Some(&"0")) {
                return Err(at_line(
                    path,
                    ln,
                    format!("`{c}`: bonds and other topology are not supported"),
                ));
            }
        } else if t.len() >= 2
            && t[0].parse::<usize>().is_ok()
            && t[1..].iter().all(|w| w.chars().all(char::is_alphabetic))
        {
            if t[0] != "0" {
                return Err(at_line(
                    path,
                    ln,
                    format!("`{c}`: bonds and other topology are not supported"),
                ));
            }
        } else {
            return Err(at_line(path, ln, format!("unrecognised header line `{c}`")));
        }
        k += 1;
    }
    let natoms = natoms.ok_or_else(|| bad(path, "header has no `N atoms` line"))?;
    for (a, name) in ["xlo xhi", "ylo yhi", "zlo zhi"].iter().enumerate() {
        if lo[a].is_nan() {
            return Err(bad(path, format!("header has no `{name}` line")));
        }
        if hi[a] <= lo[a] {
            return Err(bad(
                path,
                format!("box `{name}` has hi {:e} <= lo {:e}", hi[a], lo[a]),
            ));
        }
    }
    let mut atoms: BTreeMap<u32, AtomRow> = BTreeMap::new();
    let mut vels: BTreeMap<u32, (DVec3, DVec3, usize)> = BTreeMap::new();
    let mut seen_atoms = false;
    while k < lines.len() {
        let raw = lines[k].trim();
        let ln = k + 1;
        let name = content(raw);
        k += 1;
        if name.is_empty() {
            continue;
        }
        if !SECTIONS.contains(&name) {
            return Err(at_line(
                path,
                ln,
                format!("expected a section keyword, found `{name}`"),
            ));
        }
        let style = raw.split_once('#').map(|(_, s)| s.trim()).unwrap_or("");
        if name == "Atoms" && !style.is_empty() && style != "sphere" {
            return Err(at_line(
                path,
                ln,
                format!("atom style `{style}`: only `atom_style sphere` is supported"),
            ));
        }
        if !matches!(name, "Atoms" | "Velocities" | "Masses") {
            return Err(at_line(
                path,
                ln,
                format!("section `{name}` is not supported (atom_style sphere grains only)"),
            ));
        }
        // One blank line, then one line per entry, ending at a blank line or the next keyword.
        while k < lines.len() && content(lines[k]).is_empty() {
            k += 1;
        }
        while k < lines.len() {
            let c = content(lines[k]);
            let ln = k + 1;
            if c.is_empty() || SECTIONS.contains(&c) {
                break;
            }
            k += 1;
            let t: Vec<&str> = c.split_whitespace().collect();
            let id = || atom_id(t[0], path, ln);
            match name {
                "Masses" => {}
                "Atoms" => {
                    seen_atoms = true;
                    if t.len() != 7 && t.len() != 10 {
                        return Err(at_line(
                            path,
                            ln,
                            format!(
                                "expected `id type diameter density x y z [ix iy iz]` (7 or 10 columns), found {}",
                                t.len()
                            ),
                        ));
                    }
                    let id = id()?;
                    // Image flags are integers; the reader wraps positions and ignores them.
                    for (tok, name) in t.iter().skip(7).zip(["ix", "iy", "iz"]) {
                        if tok.parse::<i64>().is_err() {
                            return Err(at_line(
                                path,
                                ln,
                                format!("image flag {name}: `{tok}` is not an integer"),
                            ));
                        }
                    }
                    let row = AtomRow {
                        diameter: num(t[2], "diameter", path, ln)?,
                        density: num(t[3], "density", path, ln)?,
                        position: DVec3::new(
                            num(t[4], "x", path, ln)?,
                            num(t[5], "y", path, ln)?,
                            num(t[6], "z", path, ln)?,
                        ),
                        line: ln,
                    };
                    if row.diameter <= 0.0 {
                        return Err(at_line(
                            path,
                            ln,
                            format!(
                                "diameter {:e} must be > 0 (point particles are not grains)",
                                row.diameter
                            ),
                        ));
                    }
                    if atoms.insert(id, row).is_some() {
                        let id = file_id(id);
                        return Err(at_line(path, ln, format!("atom id {id} appears twice")));
                    }
                }
                _ => {
                    if t.len() != 7 {
                        return Err(at_line(
                            path,
                            ln,
                            format!(
                                "expected `id vx vy vz wx wy wz` (7 columns), found {}",
                                t.len()
                            ),
                        ));
                    }
                    let id = id()?;
                    let mut x = [0.0; 6];
                    for (c, (slot, field)) in x
                        .iter_mut()
                        .zip(["vx", "vy", "vz", "wx", "wy", "wz"])
                        .enumerate()
                    {
                        *slot = num(t[c + 1], field, path, ln)?;
                    }
                    let v = (
                        DVec3::new(x[0], x[1], x[2]),
                        DVec3::new(x[3], x[4], x[5]),
                        ln,
                    );
                    if vels.insert(id, v).is_some() {
                        let id = file_id(id);
                        return Err(at_line(
                            path,
                            ln,
                            format!("velocity of atom id {id} appears twice"),
                        ));
                    }
                }
            }
        }
    }
    if !seen_atoms {
        return Err(bad(path, "no `Atoms` section"));
    }
    if atoms.len() != natoms {
        return Err(bad(
            path,
            format!(
                "header says {natoms} atoms, `Atoms` section has {}",
                atoms.len()
            ),
        ));
    }
    if let Some((id, (_, _, ln))) = vels.iter().find(|(id, _)| !atoms.contains_key(id)) {
        let id = file_id(*id);
        return Err(at_line(
            path,
            *ln,
            format!("velocity for atom id {id}, which is not in `Atoms`"),
        ));
    }
    let origin = DVec3::from_array(lo);
    let cell = Cell::new(DVec3::from_array(hi) - origin);
    let mut p = Particles {
        cell,
        positions: Vec::with_capacity(natoms),
        radii: Vec::with_capacity(natoms),
        velocities: Vec::with_capacity(natoms),
        spins: Vec::with_capacity(natoms),
        densities: Some(Vec::with_capacity(natoms)),
        ids: Vec::with_capacity(natoms),
    };
    let mut at = Vec::with_capacity(natoms);
    // The grains in the order of the `Atoms` section, each with its id.
    let mut in_file: Vec<(&u32, &AtomRow)> = atoms.iter().collect();
    in_file.sort_unstable_by_key(|(_, a)| a.line);
    for (id, a) in in_file {
        at.push((a.line, vels.get(id).map_or(a.line, |v| v.2)));
        p.ids.push(*id);
        p.positions.push(a.position - origin);
        p.radii.push(0.5 * a.diameter);
        p.densities.as_mut().unwrap().push(a.density);
        let (v, w) = vels
            .get(id)
            .map_or((DVec3::ZERO, DVec3::ZERO), |&(v, w, _)| (v, w));
        p.velocities.push(v);
        p.spins.push(w);
    }
    finish(p, &at, path)
}

/// One atom of a dump: radius, position, velocity, spin and its 1-based line.
type DumpRow = (f64, DVec3, DVec3, DVec3, usize);

/// Parse the first frame of a LAMMPS text dump (`dump custom` with `radius x y z`, optional
/// `vx vy vz` and `omegax omegay omegaz`); `path` labels errors.
pub fn parse_dump(text: &str, path: &Path) -> Result<Particles, IoError> {
    let lines: Vec<&str> = text.lines().collect();
    let get = |k: usize| -> Result<&str, IoError> {
        lines.get(k).map(|l| l.trim()).ok_or_else(|| {
            bad(
                path,
                format!("file ends at line {k} inside the first frame"),
            )
        })
    };
    let expect = |k: usize, what: &str| -> Result<(), IoError> {
        let l = get(k)?;
        if l.starts_with(what) {
            Ok(())
        } else {
            Err(at_line(
                path,
                k + 1,
                format!("expected `{what}`, found `{l}`"),
            ))
        }
    };
    expect(0, "ITEM: TIMESTEP")?;
    expect(2, "ITEM: NUMBER OF ATOMS")?;
    let n: usize = get(3)?
        .parse()
        .map_err(|_| at_line(path, 4, "atom count is not an integer"))?;
    // Check the announced count against the file before allocating or looping for it.
    if n > lines.len().saturating_sub(9) {
        return Err(at_line(
            path,
            4,
            format!(
                "{n} atoms announced, but the file has only {} lines after `ITEM: ATOMS`",
                lines.len().saturating_sub(9)
            ),
        ));
    }
    expect(4, "ITEM: BOX BOUNDS")?;
    let flags: Vec<&str> = get(4)?["ITEM: BOX BOUNDS".len()..]
        .split_whitespace()
        .collect();
    if flags.len() != 3 {
        return Err(at_line(
            path,
            5,
            format!(
                "box bounds `{}`: a tilted (triclinic) box is not supported",
                flags.join(" ")
            ),
        ));
    }
    if let Some(f) = flags.iter().find(|f| **f != "pp") {
        return Err(at_line(
            path,
            5,
            format!(
                "boundary `{f}` is not periodic: granpack's cell is periodic in all three directions (pp pp pp)"
            ),
        ));
    }
    let mut lengths = DVec3::ZERO;
    let mut origin = DVec3::ZERO;
    for a in 0..3 {
        let t: Vec<&str> = get(5 + a)?.split_whitespace().collect();
        if t.len() != 2 {
            return Err(at_line(path, 6 + a, "expected `lo hi`"));
        }
        origin[a] = num(t[0], "box lo", path, 6 + a)?;
        lengths[a] = num(t[1], "box hi", path, 6 + a)? - origin[a];
    }
    expect(8, "ITEM: ATOMS")?;
    let cols: Vec<&str> = get(8)?["ITEM: ATOMS".len()..].split_whitespace().collect();
    let col = |name: &str| cols.iter().position(|c| *c == name);
    let need =
        |name: &str| col(name).ok_or_else(|| at_line(path, 9, format!("no `{name}` column")));
    let (cid, cr, cx, cy, cz) = (
        need("id")?,
        need("radius")?,
        need("x")?,
        need("y")?,
        need("z")?,
    );
    let cv = [col("vx"), col("vy"), col("vz")];
    let cw = [col("omegax"), col("omegay"), col("omegaz")];
    let mut rows: BTreeMap<u32, DumpRow> = BTreeMap::new();
    for k in 9..9 + n {
        let ln = k + 1;
        let t: Vec<&str> = get(k)?.split_whitespace().collect();
        if t.len() != cols.len() {
            return Err(at_line(
                path,
                ln,
                format!("expected {} columns, found {}", cols.len(), t.len()),
            ));
        }
        let id = atom_id(t[cid], path, ln)?;
        let vec3 = |c: [Option<usize>; 3], names: [&str; 3]| -> Result<DVec3, IoError> {
            let mut v = DVec3::ZERO;
            for a in 0..3 {
                if let Some(c) = c[a] {
                    v[a] = num(t[c], names[a], path, ln)?;
                }
            }
            Ok(v)
        };
        let r = num(t[cr], "radius", path, ln)?;
        let x = vec3([Some(cx), Some(cy), Some(cz)], ["x", "y", "z"])? - origin;
        let v = vec3(cv, ["vx", "vy", "vz"])?;
        let w = vec3(cw, ["omegax", "omegay", "omegaz"])?;
        if rows.insert(id, (r, x, v, w, ln)).is_some() {
            let id = file_id(id);
            return Err(at_line(path, ln, format!("atom id {id} appears twice")));
        }
    }
    if let Some(l) = lines.get(9 + n).map(|l| l.trim())
        && !l.is_empty()
        && !l.starts_with("ITEM: TIMESTEP")
    {
        return Err(at_line(
            path,
            10 + n,
            format!("more atom lines than the {n} announced"),
        ));
    }
    let mut p = Particles {
        cell: Cell::new(lengths),
        positions: Vec::with_capacity(n),
        radii: Vec::with_capacity(n),
        velocities: Vec::with_capacity(n),
        spins: Vec::with_capacity(n),
        densities: None,
        ids: Vec::with_capacity(n),
    };
    let mut at = Vec::with_capacity(n);
    // The grains in the file's order, each with its id.
    let mut in_file: Vec<(u32, DumpRow)> = rows.into_iter().collect();
    in_file.sort_unstable_by_key(|(_, row)| row.4);
    for (id, (r, x, v, w, ln)) in in_file {
        at.push((ln, ln));
        p.ids.push(id);
        p.radii.push(r);
        p.positions.push(x);
        p.velocities.push(v);
        p.spins.push(w);
    }
    finish(p, &at, path)
}
