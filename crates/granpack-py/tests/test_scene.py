"""`granpack.run_scene`: the records of `granpack run` for the same scene, keyword arguments over
the file, errors as ValueError naming the field (OSError for a missing file), and Ctrl-C that
checkpoints the running job and resumes to the same records."""

import json
import os
import signal

import pytest

import granpack
from conftest import run_cli

# N = 60, one sample of D, the cycle 1e4 -> 3.16e4 -> 1e4 (3 states); the file says seed 4.
SCENE = """version = 1
protocols = ["D"]
grains = 60
samples = 1
seed = 4
threads = 1

[cycle]
p_max = 31622.776601683792

[outputs]
write = ["records"]
"""


def records(out):
    """records.json without the wall-clock fields (the only ones two runs may differ in)."""
    return [line for line in (out / "records.json").read_text().splitlines()
            if "wall_seconds" not in line]


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tiny.toml"
    path.write_text(SCENE)
    return path


@pytest.fixture(scope="module")
def cli_run(scene_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    run_cli("run", scene_file, "--seed", 5, "--out", out)
    return out


def test_run_scene_gives_the_records_of_granpack_run(scene_file, cli_run, tmp_path):
    out = tmp_path / "py"
    r = granpack.run_scene(scene_file, out=out, seed=5)
    assert records(out) == records(cli_run)
    assert r["out"] == out
    assert out / "scene.toml" in r["files"]
    [sample] = r["records"]
    cli = json.loads((cli_run / "records.json").read_text())[0]
    assert sample["protocol"] == "D" and sample["seed"] == 5
    assert [s["index"] for s in sample["cycle"]] == [0, 1, 2]
    assert sample["cycle"][2]["packing_fraction"] == cli["cycle"][2]["packing_fraction"]
    written = (out / "scene.toml").read_text()
    assert "\nseed = 5\n" in written and "\ngrains = 60\n" in written


def test_errors_name_the_field(tmp_path, scene_file):
    bad = tmp_path / "bad.toml"
    bad.write_text("version = 1\n[cycle]\np_max = -1.0\n")
    with pytest.raises(ValueError, match=r"bad.toml:3:9: .*cycle\.p_max.*allowed range"):
        granpack.run_scene(bad, out=tmp_path / "never")
    bad.write_text("version = 1\n[cycle]\npmax = 1e5\n")
    with pytest.raises(ValueError, match=r"cycle\.pmax: unknown field .*`p_max`"):
        granpack.run_scene(bad, out=tmp_path / "never")
    bad.write_text("version = 3\n")
    with pytest.raises(ValueError, match=r"allowed: 1"):
        granpack.run_scene(bad, out=tmp_path / "never")
    with pytest.raises(ValueError, match="grains"):
        granpack.run_scene(scene_file, out=tmp_path / "never", grains=10)
    with pytest.raises(ValueError, match="threads"):
        granpack.run_scene(scene_file, out=tmp_path / "never", threads=0)
    assert not (tmp_path / "never").exists()
    with pytest.raises(FileNotFoundError):
        granpack.run_scene(tmp_path / "missing.toml")


def test_ctrl_c_checkpoints_and_the_same_call_resumes(scene_file, cli_run, tmp_path, python_sigint):
    out = tmp_path / "stopped"
    sent = []

    def interrupt(report):
        if not sent and report["steps"] > 0:
            sent.append(report["job"])
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        granpack.run_scene(scene_file, out=out, seed=5, progress=interrupt)
    assert sent == ["D#0"]
    pieces = json.loads((out / "jobs" / "pieces.json").read_text())
    assert [p["outcome"] for p in pieces] == ["a stop request"]
    granpack.run_scene(scene_file, out=out, seed=5)
    assert records(out) == records(cli_run)
