"""granpack from Python: assemble sphere packings, run compression cycles, compute elastic moduli,
and read and write the files OVITO, ASE, ParaView and LAMMPS open.

Every computation is the Rust one the ``granpack`` command line runs (the native module
``granpack._granpack``); arrays come in and go out as numpy float64 arrays in SI units.

>>> import granpack
>>> s = granpack.assemble("D", grains=50, seed=1)          # doctest: +SKIP
>>> s.positions.shape, s.record["packing_fraction"]         # doctest: +SKIP
"""

from ._granpack import (
    FORMATS,
    State,
    __version__,
    assemble,
    cycle,
    export,
    export_series,
    hard_spheres,
    import_file,
    moduli,
    run_scene,
)

__all__ = [
    "FORMATS",
    "State",
    "__version__",
    "assemble",
    "cycle",
    "export",
    "export_series",
    "hard_spheres",
    "import_file",
    "moduli",
    "run_scene",
]
