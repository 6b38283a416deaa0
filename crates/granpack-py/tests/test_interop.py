"""The exports opened by the real tools (ASE, OVITO, the vtk package), values compared to the
state the module holds: positions to 1e-12 relative, radii, velocities, spins, cell, contacts."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import granpack

ase_io = pytest.importorskip("ase.io", reason="ASE is not installed (pip install ase)")
ovito_io = pytest.importorskip("ovito.io", reason="OVITO is not installed (pip install ovito)")
vtk = pytest.importorskip("vtk", reason="vtk is not installed (pip install vtk)")
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

RTOL = 1e-12


def close(a, b):
    a = np.asarray(a)
    if a.dtype == np.float32:
        # OVITO keeps some standard properties (Radius, ...) in single precision: the value read
        # must then be the state's double rounded to float32, exactly.
        np.testing.assert_array_equal(a, np.asarray(b).astype(np.float32))
    else:
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=0)


def test_xyz_read_by_ase(assembled, tmp_path):
    path = tmp_path / "state.xyz"
    granpack.export(assembled, path, "xyz")
    atoms = ase_io.read(path, format="extxyz")
    assert len(atoms) == len(assembled)
    assert set(atoms.get_chemical_symbols()) == {"X"}
    close(atoms.positions, assembled.positions)
    close(atoms.arrays["radius"], assembled.radii)
    close(atoms.arrays["velo"], assembled.velocities)
    close(atoms.arrays["omega"], assembled.spins)
    # The labels (the assembly renumbered the grains: they are not the row indices).
    np.testing.assert_array_equal(atoms.arrays["id"], assembled.ids)
    assert (assembled.ids != np.arange(1, len(assembled) + 1)).any()
    close(atoms.cell.lengths(), assembled.cell)
    assert atoms.cell.angles().tolist() == [90.0, 90.0, 90.0]
    assert atoms.pbc.all()


def test_xyz_read_by_ovito(assembled, tmp_path):
    path = tmp_path / "state.xyz"
    granpack.export(assembled, path, "xyz")
    data = ovito_io.import_file(str(path)).compute()
    p = data.particles
    assert p.count == len(assembled)
    assert np.asarray(p.positions).dtype == np.float64
    close(np.asarray(p.positions), assembled.positions)
    close(np.asarray(p["Radius"]), assembled.radii)
    close(np.asarray(p["Velocity"]), assembled.velocities)
    close(np.asarray(p["Angular Velocity"]), assembled.spins)
    np.testing.assert_array_equal(np.asarray(p["Particle Identifier"]), assembled.ids)
    cell = np.asarray(data.cell[...])
    close(np.diag(cell[:, :3]), assembled.cell)
    assert np.count_nonzero(cell[:, :3] - np.diag(np.diag(cell[:, :3]))) == 0
    assert np.all(cell[:, 3] == 0)
    assert tuple(data.cell.pbc) == (True, True, True)


def test_cycle_xyz_is_a_trajectory(cycle_states, tmp_path):
    states = [c["state"] for c in cycle_states]
    path = tmp_path / "cycle.xyz"
    granpack.export_series(states, path, "xyz")
    frames = ase_io.read(path, index=":", format="extxyz")
    assert len(frames) == len(states)
    pipeline = ovito_io.import_file(str(path))
    assert pipeline.source.num_frames == len(states)
    for k, s in enumerate(states):
        close(frames[k].positions, s.positions)
        close(frames[k].cell.lengths(), s.cell)
        data = pipeline.compute(k)
        close(np.asarray(data.particles.positions), s.positions)
        close(np.diag(np.asarray(data.cell[...])[:, :3]), s.cell)
    # The cycle does move the grains: the frames are not copies of one state.
    assert not np.array_equal(states[0].cell, states[len(states) // 2].cell)


@pytest.fixture(scope="module")
def sheared(cycle_states):
    """The last state of the cycle: its contacts carry tangential forces (the assembled A
    state, just given friction, has none)."""
    s = cycle_states[-1]["state"]
    assert np.count_nonzero(s.contacts()["tangential_force"]) > 0
    return s


def test_dump_local_read_by_ovito_as_bonds(sheared, tmp_path):
    from ovito.modifiers import LoadTrajectoryModifier

    assembled = sheared
    dump, local = tmp_path / "state.dump", tmp_path / "contacts.local"
    granpack.export(assembled, dump, "lammps-dump")
    granpack.export(assembled, local, "lammps-local")
    pipeline = ovito_io.import_file(str(dump))
    mod = LoadTrajectoryModifier()
    mod.source.load(
        str(local),
        columns=[None, "Particle Identifiers.1", "Particle Identifiers.2", "Normal Force",
                 "Tangential Force.1", "Tangential Force.2", "Tangential Force.3",
                 None, None, None, "Sliding"],
    )
    pipeline.modifiers.append(mod)
    data = pipeline.compute()
    c = assembled.contacts()
    bonds = data.particles.bonds
    assert bonds.count == len(c["i"]) > 0
    ids = np.asarray(data.particles["Particle Identifier"])
    topo = np.asarray(bonds.topology)
    # OVITO maps the atom ids of the contact file to its particles, whose ids are the labels.
    np.testing.assert_array_equal(ids[topo[:, 0]], assembled.ids[c["i"]])
    np.testing.assert_array_equal(ids[topo[:, 1]], assembled.ids[c["j"]])
    close(np.asarray(bonds["Normal Force"]), c["normal_force"])
    close(np.asarray(bonds["Tangential Force"]), c["tangential_force"])
    np.testing.assert_array_equal(np.asarray(bonds["Sliding"]) != 0, c["sliding"])
    close(np.asarray(data.particles.positions), assembled.positions)
    close(np.asarray(data.particles["Radius"]), assembled.radii)


def read_vtp(path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    assert r.GetErrorCode() == 0
    return r.GetOutput()


def check_vtp(poly, state):
    n = len(state)
    c = state.contacts()
    pts = vtk_to_numpy(poly.GetPoints().GetData())
    pd, cd, fd = poly.GetPointData(), poly.GetCellData(), poly.GetFieldData()
    image = vtk_to_numpy(pd.GetArray("image"))
    grain = vtk_to_numpy(pd.GetArray("grain"))
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("id")), state.ids[grain])
    assert (image[:n] == 0).all() and (image[n:] == 1).all()
    close(pts[:n], state.positions)
    close(vtk_to_numpy(pd.GetArray("radius")), state.radii[grain])
    close(vtk_to_numpy(pd.GetArray("velocity"))[:n], state.velocities)
    close(vtk_to_numpy(pd.GetArray("spin"))[:n], state.spins)
    close(vtk_to_numpy(fd.GetArray("cell")).ravel(), state.cell)
    assert poly.GetNumberOfLines() == len(c["i"]) > 0
    lines = vtk_to_numpy(poly.GetLines().GetConnectivityArray()).reshape(-1, 2)
    np.testing.assert_array_equal(grain[lines[:, 0]], c["i"])
    np.testing.assert_array_equal(grain[lines[:, 1]], c["j"])
    # Every line joins grain i to j or to j's periodic image: its length is the branch length.
    close(np.linalg.norm(pts[lines[:, 1]] - pts[lines[:, 0]], axis=1),
          np.linalg.norm(c["branch"], axis=1))
    close(vtk_to_numpy(cd.GetArray("F_N")), c["normal_force"])
    close(vtk_to_numpy(cd.GetArray("F_T")), c["tangential_force"])
    np.testing.assert_array_equal(vtk_to_numpy(cd.GetArray("sliding")) != 0, c["sliding"])


def test_vtp_read_by_vtk(sheared, tmp_path):
    path = tmp_path / "state.vtp"
    granpack.export(sheared, path, "vtp")
    poly = read_vtp(path)
    check_vtp(poly, sheared)
    # some contacts cross the periodic boundary and end at an image point
    assert poly.GetNumberOfPoints() > len(sheared)


def test_pvd_collection_of_a_cycle(cycle_states, tmp_path):
    states = [c["state"] for c in cycle_states]
    path = tmp_path / "cycle.pvd"
    granpack.export_series(states, path, "vtp")
    files = [d.get("file") for d in ET.parse(path).getroot().iter("DataSet")]
    assert len(files) == len(states)
    for f, s in zip(files, states):
        check_vtp(read_vtp(tmp_path / f), s)
    if hasattr(vtk, "vtkPVDReader"):  # not in every vtk wheel
        r = vtk.vtkPVDReader()
        r.SetFileName(str(path))
        r.UpdateInformation()
        assert r.GetNumberOfTimeSteps() == len(states)


def test_the_worked_example_runs_and_its_last_state_opens_in_ovito(tmp_path):
    """examples/cycle_moduli.py, the README's worked example, at a small size: B and G printed
    for every loading state, the last state read by OVITO as the cycle's last checkpoint."""
    import subprocess
    import sys

    from conftest import ROOT

    out = tmp_path / "example"
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "cycle_moduli.py"),
         "--grains", "60", "--p-max", "1e5", "--out", str(out)],
        check=True, capture_output=True, text=True,
    )
    lines = [l for l in run.stdout.splitlines() if l.startswith("P = ")]
    assert len(lines) == 3, run.stdout  # 10 kPa, 31.6 kPa, 100 kPa: moduli on loading only
    for line in lines:
        b = float(line.split("B = ")[1].split()[0])
        g = float(line.split("G = ")[1].split()[0])
        assert b > 0 and g > 0
    last = granpack.State.load(sorted((out / "cycle").glob("state-*.ckpt"))[-1])
    data = ovito_io.import_file(str(out / "last.xyz")).compute()
    assert data.particles.count == len(last) == 60
    close(np.asarray(data.particles.positions), last.positions)
    assert (out / "cycle.pvd").exists()
