"""The Python module against the command line and its own contract: the same record for the
same seed, checkpoints shared with `granpack inspect`, shapes and dtypes, error mapping, the GIL
released during long calls."""

import json
import re
import threading
import time

import numpy as np
import pytest

import granpack
from conftest import N, PROTOCOL, SEED, run_cli


def test_assemble_record_equals_the_cli_record(assembled, tmp_path):
    run_cli("assemble", "--protocol", PROTOCOL, "--grains", N, "--seed", SEED,
            "--out", tmp_path / "cli")
    cli = json.loads((tmp_path / "cli" / "record.json").read_text())
    py = assembled.record
    assert set(py) == set(cli)
    for field in cli:
        if field == "wall_seconds":
            continue
        assert py[field] == cli[field], field
    # and the state itself, bit for bit
    back = granpack.State.load(tmp_path / "cli" / "state.ckpt")
    np.testing.assert_array_equal(back.positions, assembled.positions)
    np.testing.assert_array_equal(back.spins, assembled.spins)


def test_checkpoint_from_python_loads_in_inspect_and_back(assembled, tmp_path):
    path = tmp_path / "py.ckpt"
    assembled.save(path)
    inspected = json.loads(run_cli("inspect", path))
    back = granpack.State.load(path)
    assert back.record == inspected
    np.testing.assert_array_equal(back.positions, assembled.positions)
    np.testing.assert_array_equal(back.velocities, assembled.velocities)
    np.testing.assert_array_equal(back.radii, assembled.radii)
    np.testing.assert_array_equal(back.cell, assembled.cell)
    assert back.meta == assembled.meta
    # The measurements of the reloaded state are those of the run's record.
    for field in ("packing_fraction", "coordination", "backbone_coordination", "measured_pressure_pa"):
        assert inspected[field] == assembled.record[field], field
    # and a checkpoint of the CLI exported to xyz reads back in Python with the same grains
    run_cli("export", path, "--format", "xyz", "--out", tmp_path / "s.xyz")
    imported = granpack.import_file(tmp_path / "s.xyz", "xyz")
    np.testing.assert_array_equal(imported.positions, assembled.positions)


def test_shapes_and_dtypes(assembled):
    s = assembled
    for name in ("positions", "velocities", "spins"):
        a = getattr(s, name)
        assert a.shape == (N, 3) and a.dtype == np.float64, name
    assert s.radii.shape == (N,) and s.radii.dtype == np.float64
    assert s.cell.shape == (3,) and s.cell.dtype == np.float64
    assert len(s) == N
    c = s.contacts()
    m = len(c["i"])
    assert m > N  # a jammed packing: z ~ 6
    assert c["i"].dtype == np.int64 and c["j"].dtype == np.int64
    assert c["sliding"].dtype == np.bool_
    for name in ("normal_force", "deflection"):
        assert c[name].shape == (m,) and c[name].dtype == np.float64
    for name in ("tangential_force", "normal", "branch"):
        assert c[name].shape == (m, 3) and c[name].dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(c["normal"], axis=1), 1.0, rtol=1e-14)
    # 2 x contacts / grains is the record's coordination
    assert 2 * m / N == pytest.approx(s.record["coordination"], rel=1e-12)


def test_from_arrays_and_moduli_of_a_crystal():
    # A simple cubic crystal, slightly compressed: its contacts are the 3N lattice bonds.
    k, a = 4, 1e-3
    g = np.arange(k) * a * (1 - 1e-4)
    pos = np.array([[x, y, z] for x in g for y in g for z in g]) + 1e-5
    cell = [k * a * (1 - 1e-4)] * 3
    s = granpack.State.from_arrays(pos, np.full(len(pos), a / 2), cell)
    assert len(s.contacts()["i"]) == 3 * len(pos)
    np.testing.assert_allclose(s.positions, pos, rtol=1e-15)
    assert s.record is None


def test_errors_map_to_python_exceptions(assembled, tmp_path):
    with pytest.raises(ValueError, match="protocol"):
        granpack.assemble("E", grains=50, seed=1)
    with pytest.raises(ValueError, match="grains"):
        granpack.assemble("A", grains=1, seed=1)
    with pytest.raises(ValueError, match="pressure"):
        granpack.assemble("A", grains=50, seed=1, pressure=-1.0)
    with pytest.raises(ValueError, match="poisson_ratio"):
        granpack.assemble("A", grains=50, seed=1, material={"poisson_ratio": 0.7})
    with pytest.raises(ValueError, match="unknown field `stiffness`"):
        granpack.assemble("A", grains=50, seed=1, material={"stiffness": 1.0})
    with pytest.raises(ValueError, match="threads"):
        granpack.assemble("A", grains=50, seed=1, threads=0)
    with pytest.raises(ValueError, match="p_max"):
        granpack.cycle(assembled, p_max=-1.0)
    with pytest.raises(ValueError, match="format"):
        granpack.export(assembled, tmp_path / "x", "pdb")
    with pytest.raises(ValueError, match="positions"):
        granpack.State.from_arrays(np.zeros((3, 2)), np.ones(3), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="radii"):
        granpack.State.from_arrays(np.zeros((3, 3)), np.ones(2), [1.0, 1.0, 1.0])
    with pytest.raises(FileNotFoundError):
        granpack.State.load(tmp_path / "missing.ckpt")
    (tmp_path / "garbage.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(OSError, match="not a granpack checkpoint"):
        granpack.State.load(tmp_path / "garbage.ckpt")
    with pytest.raises(OSError):
        granpack.export(assembled, tmp_path / "no" / "such" / "dir.xyz", "xyz")
    with pytest.raises(OSError, match="line"):
        (tmp_path / "bad.xyz").write_text("2\nnothing here\n")
        granpack.import_file(tmp_path / "bad.xyz", "xyz")


def test_progress_callback_and_the_gil_is_released():
    ticks = []
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.001)

    reports = []
    t = threading.Thread(target=spin)
    t.start()
    start = time.monotonic()
    try:
        granpack.assemble("D", grains=30, seed=2, progress=reports.append)
    finally:
        stop.set()
        t.join()
    wall = time.monotonic() - start
    during = [x for x in ticks if start <= x <= start + wall]
    # The other thread ran all along (it ticks every ~1 ms when it holds the GIL when it wants it).
    assert len(during) > 0.2 * wall / 0.001 > 10, (len(during), wall)
    assert reports and {"stage", "steps", "pressure", "packing_fraction"} <= set(reports[0])


def test_progress_exception_stops_the_run():
    class Stop(Exception):
        pass

    def boom(_):
        raise Stop("from the callback")

    with pytest.raises(Stop):
        granpack.assemble("A", grains=50, seed=3, progress=boom)


def test_hard_spheres_near_carnahan_starling():
    r = granpack.hard_spheres(grains=200, phi=0.3, collisions_per_grain=20, seed=1)
    assert abs(r["reduced_pressure"] / r["carnahan_starling"] - 1) < 0.1


def state_number(stage):
    """K of a cycle stage's name, `A: state K at P Pa`."""
    return int(re.match(r"\w+: state (\d+) at ", stage).group(1))


def test_ctrl_c_leaves_a_valid_checkpoint_and_the_cycle_resumes(
    assembled, cycle_states, tmp_path, python_sigint
):
    import os
    import signal

    out = tmp_path / "cycle"
    sent = []

    def interrupt(report):
        if not sent and report["steps"] > 0:
            sent.append(report["stage"])
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        granpack.cycle(assembled, p_max=1e5, moduli="never", out=out, progress=interrupt)
    assert sent
    current = granpack.State.load(out / "current.ckpt")  # valid: magic, version, hash
    # The stop is polled at the equilibrium checks: a stage that reaches equilibrium before the
    # next poll is finished and recorded, and the checkpoint is then of a later stage.
    assert state_number(current.meta["stage"]) >= state_number(sent[0]), (current.meta, sent)
    resumed = granpack.cycle(assembled, p_max=1e5, moduli="never", out=out)
    assert len(resumed) == len(cycle_states)
    for a, b in zip(resumed, cycle_states):
        for field in a:
            if field not in ("wall_seconds", "state"):
                assert a[field] == b[field], (a["index"], field)
        np.testing.assert_array_equal(a["state"].positions, b["state"].positions)


def test_moduli_in_a_pool_of_one_thread_equal_the_default(cycle_states, tmp_path):
    state = cycle_states[0]["state"]
    m = granpack.moduli(state)
    one = granpack.moduli(state, threads=1)
    assert m["C"].shape == (6, 6) and m["C"].dtype == np.float64
    np.testing.assert_array_equal(one["C"], m["C"])
    assert m["B"] == m["bulk_pa"] > 0 and m["G"] == m["shear_pa"] > 0
    # and they are the command line's moduli of the same checkpoint
    path = tmp_path / "s.ckpt"
    state.save(path)
    cli = json.loads(run_cli("moduli", path))
    assert cli["bulk_pa"] == m["bulk_pa"] and cli["stiffness_pa"] == m["C"].tolist()
