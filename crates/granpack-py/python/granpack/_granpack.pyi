"""Type stubs of the native module granpack._granpack (crates/granpack-py/src)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_F64 = npt.NDArray[np.float64]

FORMATS: str
__version__: str

class State:
    """A simulation state (the contents of a granpack checkpoint)."""

    @property
    def positions(self) -> _F64:
        """Grain centres (m), shape (N, 3)."""
    @property
    def velocities(self) -> _F64:
        """Velocities (m/s), shape (N, 3)."""
    @property
    def spins(self) -> _F64:
        """Angular velocities (rad/s), shape (N, 3)."""
    @property
    def radii(self) -> _F64:
        """Radii (m), shape (N,)."""
    @property
    def masses(self) -> _F64:
        """Masses (kg), shape (N,)."""
    @property
    def cell(self) -> _F64:
        """Lengths of the periodic cell (m), shape (3,)."""
    @property
    def pressure(self) -> float: ...
    @property
    def packing_fraction(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def meta(self) -> Dict[str, str]: ...
    @property
    def record(self) -> Optional[Dict[str, Any]]:
        """The fields of record.json (None for a state without protocol)."""
    def contacts(self) -> Dict[str, np.ndarray]:
        """i, j (int64), normal_force, deflection (N,), tangential_force, normal, branch (N, 3), sliding (bool)."""
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path) -> "State": ...
    @staticmethod
    def from_arrays(
        positions: npt.ArrayLike,
        radii: npt.ArrayLike,
        cell: Sequence[float],
        material: Optional[Mapping[str, float]] = None,
        velocities: Optional[npt.ArrayLike] = None,
        spins: Optional[npt.ArrayLike] = None,
        pressure: float = 1e4,
    ) -> "State": ...
    def __len__(self) -> int: ...

def assemble(
    protocol: str,
    grains: int,
    seed: int,
    pressure: float = 1e4,
    material: Optional[Mapping[str, float]] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> State: ...
def cycle(
    state: State,
    p_max: float = 1e8,
    out: Optional[_Path] = None,
    moduli: str = "ascending",
    max_inertia: Optional[float] = None,
    unloading_max_inertia: Optional[float] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> List[Dict[str, Any]]: ...
def moduli(state: State, geometric: bool = False, threads: Optional[int] = None) -> Dict[str, Any]: ...
def hard_spheres(
    grains: int, phi: float, collisions_per_grain: float = 50.0, seed: int = 1
) -> Dict[str, Any]: ...
def run_scene(
    path: _Path,
    out: Optional[_Path] = None,
    threads: Optional[int] = None,
    samples: Optional[int] = None,
    grains: Optional[int] = None,
    seed: Optional[int] = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> Dict[str, Any]: ...
def export(state: State, path: _Path, format: str) -> None: ...
def export_series(states: List[State], path: _Path, format: str) -> None: ...
def import_file(path: _Path, format: str, pressure: float = 1e4) -> State: ...
