"""Type stubs of magswarm's compiled module (python/src). Users call the functions of
``magswarm`` (``__init__.py``); these are the arrays-in, dicts-out primitives behind them."""

from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

class DeviceError(RuntimeError):
    """The GPU could not be opened or refused a job (the message says which, and what to do)."""

class Device:
    """A GPU device (wgpu adapter) for magswarm's float32 kernels."""

    def __init__(self, adapter: Optional[str] = None) -> None:
        """Opens the first adapter whose name contains ``adapter`` (case-insensitive), or the
        one the environment selects (WGPU_BACKEND, WGPU_ADAPTER_NAME, WGPU_POWER_PREF)."""
    @property
    def name(self) -> str: ...
    @property
    def backend(self) -> str: ...
    @property
    def device_type(self) -> str: ...
    @property
    def adapter(self) -> str: ...

class Scene:
    """A scene file: magnets, and the workspace, robots and run settings when it has them."""

    @staticmethod
    def from_toml(path: str) -> "Scene": ...
    @staticmethod
    def from_str(text: str, origin: str = "<string>") -> "Scene": ...
    @staticmethod
    def default() -> "Scene": ...
    def magnets(self) -> npt.NDArray[np.float64]:
        """(m, 13): dimension, polarization, position, quaternion [x, y, z, w]."""
    @property
    def origin(self) -> str: ...
    @property
    def name(self) -> Optional[str]: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def robot_count(self) -> int: ...

def check_magnet(row: Sequence[float], what: str = "Cuboid") -> tuple[list[float], list[str]]:
    """Checks one magnet's 13 numbers; returns its unit quaternion and warnings."""

def field(
    magnets: npt.NDArray[np.float64],
    points_xyz: npt.NDArray[np.float64],
    backend: str = "auto",
    device: Optional[Device] = None,
    jacobian: bool = True,
) -> dict[str, Any]:
    """{"B": (n, 3), "J": (n, 3, 3) when asked, "backend", "adapter", "precision", "notes"}."""

def field_map(
    magnets: npt.NDArray[np.float64],
    origin: Sequence[float],
    u_axis: Sequence[float],
    v_axis: Sequence[float],
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    resolution: tuple[int, int],
    quantities: Sequence[str],
    robot_radius: float = 250e-6,
    robot_ms: float = 1.0e6,
    backend: str = "auto",
    device: Optional[Device] = None,
) -> dict[str, Any]: ...
def swarm(
    scene: Scene,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    backend: str = "auto",
    device: Optional[Device] = None,
) -> dict[str, Any]: ...
def basin(
    scene: Scene,
    resolution: tuple[int, int] = (64, 64),
    duration: Optional[float] = None,
    tolerance: Optional[float] = None,
    population: int = 0,
    backend: str = "auto",
    device: Optional[Device] = None,
) -> dict[str, Any]: ...
