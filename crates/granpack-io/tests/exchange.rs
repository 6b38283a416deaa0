//! Exchange formats: export → import round trips (bit-exact), refusals of bad files, and the
//! real LAMMPS reading an exported data file (when an `lmp` binary is installed).

use glam::DVec3;
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_io::{Format, Particles, export, export_text, import, lammps, xyz};
use granpack_md::{MdParams, Simulation, StressTarget};
use std::path::Path;

/// A compressed, jittered simple cubic lattice with random velocities, run a little so that it
/// has contacts, tangential forces and spins.
fn sample() -> Simulation {
    let a = 1e-3;
    let h = 3e-5;
    let k = 5;
    let spacing = a - h;
    let cell = Cell::cubic(spacing * k as f64);
    let mut rng = Rng::new(3);
    let mut pos = Vec::new();
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                let j = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5;
                pos.push((DVec3::new(x as f64, y as f64, z as f64) + 0.5) * spacing + j * 0.3 * h);
            }
        }
    }
    let m = Material::default();
    let n = pos.len();
    let radii = (0..n)
        .map(|_| 0.5 * a * (1.0 + 0.01 * (rng.uniform() - 0.5)))
        .collect();
    let mut g = Grains::at_rest(pos, radii, &m);
    for v in g.velocities.iter_mut() {
        *v = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.01;
    }
    let mut sim =
        Simulation::new(cell, g, MdParams::default(), StressTarget::fixed_cell(5e4)).unwrap();
    sim.run_steps(30);
    // Renumbered, so that the labels the files carry are not the grains' indices.
    sim.sort_spatially();
    sim
}

fn assert_same_grains(back: &Particles, sim: &Simulation, with_density: bool) {
    let g = sim.grains();
    assert_eq!(back.cell, *sim.cell());
    assert_eq!(back.positions, g.positions);
    assert_eq!(back.radii, g.radii);
    assert_eq!(back.velocities, g.velocities);
    assert_eq!(back.spins, g.spins);
    assert_eq!(back.ids, g.ids);
    assert!(g.ids.iter().enumerate().any(|(k, &id)| id as usize != k));
    assert!(
        g.spins.iter().any(|w| *w != DVec3::ZERO),
        "sample should have spins"
    );
    if with_density {
        assert_eq!(
            back.densities.as_deref(),
            Some(vec![2500.0; g.len()].as_slice())
        );
    }
}

fn round_trip(format: Format) -> (Simulation, Particles) {
    let sim = sample();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.out");
    export(&sim, format, &path).unwrap();
    let back = import(&path, format).unwrap();
    (sim, back)
}

#[test]
fn lammps_data_round_trip_is_bit_exact() {
    let (sim, back) = round_trip(Format::LammpsData);
    assert_same_grains(&back, &sim, true);
    // The rebuilt state has the same masses, inertia and material, and fresh contacts.
    let sim2 = back
        .to_simulation(MdParams::default(), 5e4, Path::new("x"))
        .unwrap();
    assert_eq!(sim2.grains().masses, sim.grains().masses);
    assert_eq!(sim2.grains().inertia, sim.grains().inertia);
    assert_eq!(sim2.contact_count(), sim.contact_count());
    assert!(
        sim2.contacts()
            .iter()
            .all(|c| c.tangential_force == DVec3::ZERO)
    );
}

#[test]
fn lammps_data_density_sets_the_material() {
    let sim = sample();
    let text = export_text(&sim, Format::LammpsData).replace(" 2.5e3 ", " 7.8e3 ");
    let p = lammps::parse_data(&text, Path::new("steel.data")).unwrap();
    let m = p
        .material(Material::default(), Path::new("steel.data"))
        .unwrap();
    assert_eq!(m.density, 7800.0);
    assert_eq!(m.young_modulus, 70e9);
    // Mixed densities are refused.
    let mixed = export_text(&sim, Format::LammpsData).replacen(" 2.5e3 ", " 7.8e3 ", 1);
    let p = lammps::parse_data(&mixed, Path::new("m.data")).unwrap();
    let e = p
        .material(Material::default(), Path::new("m.data"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("different densities"), "{e}");
}

#[test]
fn lammps_dump_round_trip_is_bit_exact() {
    let (sim, back) = round_trip(Format::LammpsDump);
    assert_same_grains(&back, &sim, false);
    assert_eq!(back.densities, None);
}

#[test]
fn xyz_round_trip_is_bit_exact() {
    let (sim, back) = round_trip(Format::Xyz);
    assert_same_grains(&back, &sim, false);
}

#[test]
fn vtk_has_grains_and_contact_lines_with_forces() {
    let sim = sample();
    let text = export_text(&sim, Format::Vtk);
    let lines: Vec<&str> = text.lines().collect();
    let contacts = sim.contacts();
    assert!(!contacts.is_empty());
    let find = |prefix: &str| lines.iter().position(|l| l.starts_with(prefix)).unwrap();
    let np: usize = lines[find("POINTS")]
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let crossing = contacts
        .iter()
        .filter(|c| c.shift != glam::IVec3::ZERO)
        .count();
    assert!(
        crossing > 0,
        "a periodic sample has contacts across the boundary"
    );
    assert_eq!(np, sim.grains().len() + crossing);
    let kl = find("LINES");
    assert_eq!(
        lines[kl],
        format!("LINES {} {}", contacts.len(), 3 * contacts.len())
    );
    // Every line joins i to j or to j's image, at distance |r_ij|.
    let pts: Vec<DVec3> = lines[find("POINTS") + 1..find("POINTS") + 1 + np]
        .iter()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            DVec3::new(v[0], v[1], v[2])
        })
        .collect();
    for (c, l) in contacts.iter().zip(&lines[kl + 1..]) {
        let v: Vec<usize> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
        assert_eq!(v[1], c.i);
        assert!(
            (pts[v[2]] - pts[v[1]] - c.branch).length() <= 1e-15,
            "line does not follow the branch vector"
        );
    }
    let kf = find("SCALARS F_N") + 2;
    for (c, l) in contacts.iter().zip(&lines[kf..]) {
        assert_eq!(l.parse::<f64>().unwrap(), c.normal_force);
    }
    let kt = find("SCALARS F_T") + 2;
    for (c, l) in contacts.iter().zip(&lines[kt..]) {
        assert_eq!(l.parse::<f64>().unwrap(), c.tangential_force.length());
    }
    assert!(contacts.iter().any(|c| c.tangential_force.length() > 0.0));
    assert!(import(Path::new("x.vtk"), Format::Vtk).is_err());
}

fn err_of(r: Result<Particles, granpack_io::IoError>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn bad_files_are_refused_clearly() {
    let sim = sample();
    let p = Path::new("bad.data");
    let data = export_text(&sim, Format::LammpsData);
    // Tilted box.
    let tilted = data.replace("zlo zhi\n", "zlo zhi\n1e-4 0 0 xy xz yz\n");
    assert!(err_of(lammps::parse_data(&tilted, p)).contains("triclinic"));
    // A malformed atom line, with its line number.
    let mut lines: Vec<String> = data.lines().map(String::from).collect();
    let k = lines.iter().position(|l| l.starts_with("Atoms")).unwrap() + 5;
    lines[k] = lines[k].replacen(" 1 ", " 1 oops ", 1);
    let e = err_of(lammps::parse_data(&lines.join("\n"), p));
    assert!(
        e.contains(&format!("line {}:", k + 1)) && e.contains("columns"),
        "{e}"
    );
    lines[k] = "5 1 1e-3 2500 0.1 nan 0.2".into();
    let e = err_of(lammps::parse_data(&lines.join("\n"), p));
    assert!(e.contains(&format!("line {}: y", k + 1)), "{e}");
    // Other atom styles, count mismatch.
    assert!(
        err_of(lammps::parse_data(
            &data.replace("Atoms # sphere", "Atoms # atomic"),
            p
        ))
        .contains("atom_style sphere")
    );
    assert!(
        err_of(lammps::parse_data(
            &data.replace("125 atoms", "126 atoms"),
            p
        ))
        .contains("126 atoms")
    );
    // Non-periodic or tilted dumps.
    let dump = export_text(&sim, Format::LammpsDump);
    let e = err_of(lammps::parse_dump(&dump.replace("pp pp pp", "pp ff pp"), p));
    assert!(e.contains("line 5") && e.contains("not periodic"), "{e}");
    assert!(
        err_of(lammps::parse_dump(
            &dump.replace("pp pp pp", "xy xz yz pp pp pp"),
            p
        ))
        .contains("triclinic")
    );
    // XYZ: open boundaries, tilted lattice, short line.
    let x = export_text(&sim, Format::Xyz);
    assert!(
        err_of(xyz::parse_xyz(
            &x.replace("pbc=\"T T T\"", "pbc=\"T F T\""),
            p
        ))
        .contains("periodic")
    );
    let tilted = x.replacen(" 0 0 0 ", " 1e-4 0 0 ", 1);
    assert!(err_of(xyz::parse_xyz(&tilted, p)).contains("non-diagonal"));
    let short: Vec<&str> = x.lines().collect();
    let mut short: Vec<String> = short.iter().map(|s| s.to_string()).collect();
    short[7] = "G 1 2 3".into();
    assert!(err_of(xyz::parse_xyz(&short.join("\n"), p)).contains("line 8: expected 12 columns"));
    // Unknown format names.
    assert!("pdb".parse::<Format>().unwrap_err().contains("lammps-data"));
}

fn find_lmp() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["lmp", "lmp_serial", "lmp_stable", "lmp_mpi"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

#[test]
fn lammps_reads_the_exported_data_file() {
    let Some(lmp) = find_lmp() else {
        eprintln!("skipped: lmp not installed (Debian package `lammps`)");
        return;
    };
    let sim = sample();
    let dir = tempfile::tempdir().unwrap();
    export(&sim, Format::LammpsData, &dir.path().join("state.data")).unwrap();
    let script = "units si\natom_style sphere\nboundary p p p\nread_data state.data\n\
                  write_dump all custom out.dump id type radius mass x y z vx vy vz omegax omegay omegaz \
                  modify format float %.17g\n";
    std::fs::write(dir.path().join("in.check"), script).unwrap();
    let out = std::process::Command::new(&lmp)
        .args(["-in", "in.check", "-log", "none", "-screen", "none"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{} failed: {}",
        lmp.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let dump_path = dir.path().join("out.dump");
    let text = std::fs::read_to_string(&dump_path).unwrap();
    let back = lammps::parse_dump(&text, &dump_path).unwrap();
    assert_same_grains(&back, &sim, false);
    // LAMMPS's masses are density · π d³/6: the same as granpack's to round-off.
    let lines: Vec<&str> = text.lines().collect();
    let masses: Vec<f64> = lines[9..]
        .iter()
        .map(|l| l.split_whitespace().nth(3).unwrap().parse().unwrap())
        .collect();
    for (m, g) in masses.iter().zip(&sim.grains().masses) {
        assert!(
            ((m - g) / g).abs() < 1e-15,
            "LAMMPS mass {m} vs granpack {g}"
        );
    }
}

#[test]
fn dump_local_has_one_entry_per_contact_with_its_forces() {
    let sim = sample();
    let text = export_text(&sim, Format::LammpsLocal);
    let lines: Vec<&str> = text.lines().collect();
    let contacts = sim.contacts();
    assert_eq!(lines[3].parse::<usize>().unwrap(), contacts.len());
    assert_eq!(
        lines[8],
        format!("ITEM: ENTRIES {}", lammps::DUMP_LOCAL_COLUMNS)
    );
    assert_eq!(lines.len(), 9 + contacts.len());
    for (c, l) in contacts.iter().zip(&lines[9..]) {
        let t: Vec<&str> = l.split_whitespace().collect();
        assert_eq!(t.len(), 11);
        assert_eq!(
            (
                t[1].parse::<usize>().unwrap(),
                t[2].parse::<usize>().unwrap()
            ),
            (
                sim.grains().ids[c.i] as usize + 1,
                sim.grains().ids[c.j] as usize + 1
            )
        );
        assert_eq!(t[3].parse::<f64>().unwrap(), c.normal_force);
        let ft = DVec3::new(
            t[4].parse().unwrap(),
            t[5].parse().unwrap(),
            t[6].parse().unwrap(),
        );
        assert_eq!(ft, c.tangential_force);
        assert_eq!(t[10] == "1", c.sliding);
    }
    assert!(import(Path::new("x.local"), Format::LammpsLocal).is_err());
}

#[test]
fn series_are_multi_frame_files_or_a_pvd_collection() {
    let a = sample();
    let mut b = a.clone();
    b.run_steps(5);
    let dir = tempfile::tempdir().unwrap();
    let sims = [a.clone(), b.clone()];
    // xyz: two frames, each the state's own text
    let xyz = dir.path().join("c.xyz");
    granpack_io::export_series(&sims, Format::Xyz, &xyz).unwrap();
    let text = std::fs::read_to_string(&xyz).unwrap();
    assert_eq!(
        text,
        export_text(&a, Format::Xyz) + &export_text(&b, Format::Xyz)
    );
    // lammps dump: frame k at time step k
    let dump = dir.path().join("c.dump");
    granpack_io::export_series(&sims, Format::LammpsDump, &dump).unwrap();
    let text = std::fs::read_to_string(&dump).unwrap();
    let steps: Vec<&str> = text
        .lines()
        .zip(text.lines().skip(1))
        .filter(|(l, _)| *l == "ITEM: TIMESTEP")
        .map(|(_, s)| s)
        .collect();
    assert_eq!(steps, ["0", "1"]);
    // vtp: the collection names one file per state, each the state's own .vtp
    let pvd = dir.path().join("c.pvd");
    granpack_io::export_series(&sims, Format::Vtp, &pvd).unwrap();
    let collection = std::fs::read_to_string(&pvd).unwrap();
    for (k, sim) in sims.iter().enumerate() {
        let name = format!("c-{k:02}.vtp");
        assert!(collection.contains(&format!(
            "timestep=\"{k}\" group=\"\" part=\"0\" file=\"{name}\""
        )));
        let vtp = std::fs::read_to_string(dir.path().join(&name)).unwrap();
        assert_eq!(vtp, export_text(sim, Format::Vtp));
    }
    // refused: one-state formats, a vtp series not named .pvd, an empty series
    for (format, path) in [
        (Format::LammpsData, "d.data"),
        (Format::Vtk, "d.vtk"),
        (Format::Vtp, "d.vtp"),
    ] {
        let p = dir.path().join(path);
        assert!(
            granpack_io::export_series(&sims, format, &p).is_err(),
            "{format}"
        );
        assert!(!p.exists());
    }
    assert!(granpack_io::export_series(&[], Format::Xyz, &dir.path().join("e.xyz")).is_err());
}

/// Rows come back in the file's order, each with its file id as its label, whatever the order
/// of the ids; a file without ids (XYZ) labels its rows in order; repeated and zero ids are
/// refused naming the line.
#[test]
fn atom_ids_are_the_grains_labels() {
    let sim = sample();
    let p = Path::new("ids");
    let g = sim.grains();
    for format in [Format::LammpsData, Format::LammpsDump, Format::Xyz] {
        let back = match format {
            Format::LammpsData => lammps::parse_data(&export_text(&sim, format), p),
            Format::LammpsDump => lammps::parse_dump(&export_text(&sim, format), p),
            _ => xyz::parse_xyz(&export_text(&sim, format), p),
        }
        .unwrap();
        assert_eq!(back.ids, g.ids, "{format:?}");
        assert_eq!(back.positions, g.positions, "{format:?}");
    }
    // The first grain's line, in each text.
    let first = |text: &str, prefix: &str| -> usize {
        text.lines()
            .position(|l| l.starts_with(prefix))
            .expect("grain line")
    };
    let with_line = |text: &str, k: usize, f: &dyn Fn(&str) -> String| -> String {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[k] = f(&lines[k]);
        lines.join("\n") + "\n"
    };
    // LAMMPS data: the second atom takes the first one's id.
    let data = export_text(&sim, Format::LammpsData);
    let k = first(&data, &format!("{} 1 ", g.ids[0] + 1));
    let first_id = data
        .lines()
        .nth(k)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_string();
    let dup = with_line(&data, k + 1, &|l| {
        let rest: Vec<&str> = l.splitn(2, ' ').collect();
        format!("{first_id} {}", rest[1])
    });
    let e = err_of(lammps::parse_data(&dup, p));
    assert!(
        e.contains(&format!("line {}: atom id {first_id} appears twice", k + 2)),
        "{e}"
    );
    let zero = with_line(&data, k, &|l| format!("0 {}", l.split_once(' ').unwrap().1));
    let e = err_of(lammps::parse_data(&zero, p));
    assert!(
        e.contains(&format!(
            "line {}: atom id `0` is not an integer in [1, ",
            k + 1
        )),
        "{e}"
    );
    // XYZ: a repeated id; no id column at all.
    let x = export_text(&sim, Format::Xyz);
    let last = |l: &str| l.rsplit_once(' ').unwrap().0.to_string();
    let dup = with_line(&x, 3, &|l| format!("{} {}", last(l), g.ids[0] + 1));
    let e = err_of(xyz::parse_xyz(&dup, p));
    assert!(
        e.contains(&format!("line 4: atom id {} appears twice", g.ids[0] + 1)),
        "{e}"
    );
    let bare: Vec<String> = x
        .lines()
        .enumerate()
        .map(|(k, l)| match k {
            0 => l.to_string(),
            1 => l.replace(":id:I:1", ""),
            _ => last(l),
        })
        .collect();
    let back = xyz::parse_xyz(&(bare.join("\n") + "\n"), p).unwrap();
    assert_eq!(back.ids, (0..g.len() as u32).collect::<Vec<_>>());
    assert_eq!(back.positions, g.positions);
    let typed = x.replacen(":id:I:1", ":id:R:1", 1);
    assert!(err_of(xyz::parse_xyz(&typed, p)).contains("property `id` must be I:1"));
}
