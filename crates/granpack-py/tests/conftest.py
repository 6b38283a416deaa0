"""Shared fixtures: one N = 50 assembly and a short cycle, made once per test session.

The `granpack` command line is found as $GRANPACK_BIN, else target/{debug,release}/granpack of
the workspace (CARGO_TARGET_DIR honoured)."""

import os
import pathlib
import shutil
import subprocess

import pytest

import granpack

ROOT = pathlib.Path(__file__).resolve().parents[3]
N, SEED, PROTOCOL = 50, 1, "A"


def granpack_bin():
    if os.environ.get("GRANPACK_BIN"):
        return os.environ["GRANPACK_BIN"]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("debug", "release"):
        p = target / profile / "granpack"
        if p.exists():
            return str(p)
    found = shutil.which("granpack")
    if found:
        return found
    pytest.fail("no granpack binary: build it with `cargo build -p granpack-cli` or set GRANPACK_BIN")


def run_cli(*args):
    return subprocess.run(
        [granpack_bin(), *map(str, args)], check=True, capture_output=True, text=True
    ).stdout


@pytest.fixture(scope="session")
def assembled():
    """The Python assembly of N = 50 grains with protocol A, seed 1."""
    return granpack.assemble(PROTOCOL, grains=N, seed=SEED)


@pytest.fixture(scope="session")
def cycle_states(assembled):
    """A short cycle 10 kPa -> 100 kPa -> 10 kPa of the assembled state (no moduli)."""
    return granpack.cycle(assembled, p_max=1e5, moduli="never")


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the duration of a test, which sends itself SIGINT.

    A process started in the background by a non-interactive shell (`cmd &`, as CI runners
    and `nohup` do) inherits SIGINT ignored, and Python then installs no handler. Importing
    `ovito` (test_interop) then installs OVITO's C-level SIGINT handler, which crashes the
    process when the signal arrives while the main thread does not hold the GIL — with no
    granpack code involved: `import ovito.io` and `os.kill(os.getpid(), SIGINT)` from a thread
    while the main thread sleeps does it. Ctrl-C means KeyboardInterrupt only under Python's
    handler, so the tests of granpack's Ctrl-C install it."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
