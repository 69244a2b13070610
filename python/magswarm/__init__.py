"""magswarm from Python: fields, Jacobians, field maps, swarms and basins of permanent-magnet
actuators, on the f64 CPU reference or magswarm's float32 GPU kernels.

Conventions are magpylib's (docs/conventions.md): SI units, a cuboid's ``dimension`` is its
full edge lengths (m), ``polarization`` is J = mu0 M in tesla in the magnet's own frame,
``position`` its centre and ``orientation`` the rotation from its frame to the parent frame.
Moving a magpylib script to magswarm is one call::

    import magpylib as magpy, magswarm
    cube = magpy.magnet.Cuboid(dimension=(0.02, 0.02, 0.01), polarization=(0, 0, 1.3))
    B = magswarm.getB(magswarm.from_magpylib(cube), [[0.0, 0.0, 0.05]])

Arrays from the CPU path (``backend="cpu"``) are float64; from the GPU path float32 (the
kernels' precision: docs/gpu.md). ``backend="auto"`` (the default) uses a GPU when one exists
(lavapipe counts) and says so when it falls back to the CPU path (a ``RuntimeWarning``).
The division of work between this file and the compiled ``magswarm._native`` is in
docs/python.md.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Iterable, Sequence, Union

import numpy as np

from . import _native
from ._native import Device, DeviceError

__version__: str = _native.__version__

__all__ = [
    "Actuator",
    "Cuboid",
    "Device",
    "DeviceError",
    "Scene",
    "basin",
    "field_map",
    "from_magpylib",
    "getB",
    "getJ",
    "swarm",
]


def _vec(value: Any, n: int, what: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},); got shape {a.shape}")
    return a


def _quaternion(orientation: Any, what: str) -> np.ndarray:
    """A unit quaternion [x, y, z, w] from None, a scipy Rotation or four numbers."""
    if orientation is None:
        return np.array([0.0, 0.0, 0.0, 1.0])
    as_quat = getattr(orientation, "as_quat", None)
    if callable(as_quat):  # scipy.spatial.transform.Rotation: scalar-last [x, y, z, w]
        q = np.asarray(as_quat(), dtype=np.float64)
        if q.shape != (4,):
            raise ValueError(
                f"{what}: orientation holds {q.reshape(-1, 4).shape[0]} rotations; magswarm "
                "takes one pose per magnet (a magpylib path of several poses is not supported)"
            )
        return q
    return _vec(orientation, 4, f"{what}: orientation quaternion [x, y, z, w]")


class Cuboid:
    """A homogeneously magnetized cuboid in magpylib's conventions.

    Parameters
    ----------
    dimension : (3,) array-like
        Full edge lengths along the magnet's local x, y, z, m (all positive).
    polarization : (3,) array-like
        J = mu0 M in tesla, in the magnet's local frame.
    position : (3,) array-like
        Centre in the parent (actuator) frame, m.
    orientation : scipy Rotation, (4,) quaternion [x, y, z, w], or None
        Rotation from the magnet's frame to the parent frame (None: none). A quaternion that
        is not of unit norm is normalised with a warning, as in a scene file.
    """

    __slots__ = ("dimension", "polarization", "position", "quaternion")

    def __init__(
        self,
        dimension: Any,
        polarization: Any,
        position: Any = (0.0, 0.0, 0.0),
        orientation: Any = None,
    ) -> None:
        d = _vec(dimension, 3, "Cuboid: dimension")
        j = _vec(polarization, 3, "Cuboid: polarization")
        p = _vec(position, 3, "Cuboid: position")
        q = _quaternion(orientation, "Cuboid")
        unit, notes = _native.check_magnet(np.concatenate([d, j, p, q]).tolist(), "Cuboid")
        for n in notes:
            warnings.warn(n, RuntimeWarning, stacklevel=2)
        self.dimension = d
        self.polarization = j
        self.position = p
        self.quaternion = np.asarray(unit, dtype=np.float64)

    @property
    def orientation(self) -> Any:
        """The orientation as a scipy Rotation (needs scipy)."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_quat(self.quaternion)

    def _row(self) -> np.ndarray:
        return np.concatenate([self.dimension, self.polarization, self.position, self.quaternion])

    def __repr__(self) -> str:
        return (
            f"magswarm.Cuboid(dimension={self.dimension.tolist()}, "
            f"polarization={self.polarization.tolist()}, position={self.position.tolist()}, "
            f"orientation={self.quaternion.tolist()})"
        )


class Actuator:
    """Several magnets in one frame; their fields add (like a magpylib Collection)."""

    __slots__ = ("magnets",)

    def __init__(self, magnets: Iterable[Cuboid]) -> None:
        self.magnets: list[Cuboid] = list(magnets)
        for i, m in enumerate(self.magnets):
            if not isinstance(m, Cuboid):
                raise TypeError(
                    f"Actuator: magnets[{i}] is a {type(m).__name__}; give magswarm.Cuboid "
                    "objects (magswarm.from_magpylib converts magpylib magnets)"
                )

    @classmethod
    def _from_array(cls, rows: np.ndarray) -> "Actuator":
        return cls(Cuboid(r[0:3], r[3:6], r[6:9], r[9:13]) for r in rows)

    def _array(self) -> np.ndarray:
        if not self.magnets:
            return np.zeros((0, 13))
        return np.stack([m._row() for m in self.magnets])

    def __len__(self) -> int:
        return len(self.magnets)

    def __repr__(self) -> str:
        return f"magswarm.Actuator({len(self.magnets)} magnets)"


class Scene:
    """A scene file: the actuator's magnets and, when it has them, the workspace, fluid,
    robots and run settings (docs/swarm.md). Its warnings are shown as ``RuntimeWarning``."""

    __slots__ = ("_native",)

    def __init__(self, native: "_native.Scene") -> None:
        self._native = native
        for w in native.warnings:
            warnings.warn(w, RuntimeWarning, stacklevel=3)

    @classmethod
    def from_toml(cls, path: Union[str, "os.PathLike[str]"]) -> "Scene":
        """Reads and checks a scene file, as the CLI's ``--scene`` does."""
        return cls(_native.Scene.from_toml(os.fspath(path)))

    @classmethod
    def from_str(cls, text: str, origin: str = "<string>") -> "Scene":
        """Parses scene text; ``origin`` names it in messages."""
        return cls(_native.Scene.from_str(text, origin))

    @classmethod
    def default(cls) -> "Scene":
        """The embedded default scene (what the CLI runs without ``--scene``)."""
        return cls(_native.Scene.default())

    @property
    def actuator(self) -> Actuator:
        """The scene's magnets."""
        return Actuator._from_array(self._native.magnets())

    @property
    def origin(self) -> str:
        return self._native.origin

    @property
    def name(self) -> "str | None":
        return self._native.name

    @property
    def robot_count(self) -> int:
        return self._native.robot_count

    def __repr__(self) -> str:
        return repr(self._native)


def _is_magpylib(obj: Any) -> bool:
    return type(obj).__module__.split(".")[0] == "magpylib"


def _magpylib_cuboid(obj: Any, what: str) -> Cuboid:
    pol = getattr(obj, "polarization", None)
    if pol is None:
        raise ValueError(f"{what}: the magpylib Cuboid has no polarization (nor magnetization)")
    dim = getattr(obj, "dimension", None)
    if dim is None:
        raise ValueError(f"{what}: the magpylib Cuboid has no dimension")
    pos = np.asarray(obj.position, dtype=np.float64)
    if pos.shape != (3,):
        raise ValueError(
            f"{what}: the magpylib Cuboid has a path of {pos.reshape(-1, 3).shape[0]} poses; "
            "magswarm takes one pose per magnet (keep one, e.g. obj.reset_path())"
        )
    return Cuboid(dim, pol, pos, obj.orientation)


def from_magpylib(obj: Any) -> Actuator:
    """The magswarm Actuator of a magpylib ``Cuboid`` or ``Collection`` of them (nested
    collections included; poses are taken in the global frame, as magpylib computes them).

    Raises ``TypeError`` for any other object or source class (Cylinder, Sphere, Dipole,
    CustomSource, ...), naming it; sensors inside a collection are not sources and are
    skipped.
    """
    if not _is_magpylib(obj):
        raise TypeError(
            f"from_magpylib takes a magpylib Cuboid or Collection; got {type(obj).__name__} "
            f"from module {type(obj).__module__}"
        )
    kind = type(obj).__name__
    if kind == "Cuboid":
        return Actuator([_magpylib_cuboid(obj, "Cuboid")])
    if kind == "Collection":
        cubes = []
        for i, s in enumerate(obj.sources_all):
            k = type(s).__name__
            if k != "Cuboid":
                raise TypeError(
                    f"from_magpylib: source {i} of the Collection is a magpylib {k}; magswarm "
                    "supports Cuboid magnets only"
                )
            cubes.append(_magpylib_cuboid(s, f"Collection source {i}"))
        if not cubes:
            raise ValueError("from_magpylib: the Collection holds no sources")
        return Actuator(cubes)
    raise TypeError(
        f"from_magpylib: a magpylib {kind} is not supported; magswarm supports Cuboid magnets, "
        "alone or in a Collection"
    )


Sources = Union[Cuboid, Actuator, Scene, Any, Sequence[Any]]


def _magnets(sources: Sources) -> np.ndarray:
    """The (m, 13) float64 array of any accepted sources (their fields add)."""
    if isinstance(sources, Cuboid):
        return sources._row()[None, :]
    if isinstance(sources, Actuator):
        return sources._array()
    if isinstance(sources, Scene):
        return np.asarray(sources._native.magnets())
    if isinstance(sources, _native.Scene):
        return np.asarray(sources.magnets())
    if _is_magpylib(sources):
        return from_magpylib(sources)._array()
    if isinstance(sources, (list, tuple)):
        parts = [_magnets(s) for s in sources]
        return np.concatenate(parts) if parts else np.zeros((0, 13))
    raise TypeError(
        f"sources: a {type(sources).__name__} is not a source; give a magswarm.Cuboid, "
        "Actuator or Scene, a magpylib Cuboid or Collection, or a list of these"
    )


_BACKENDS = ("auto", "gpu", "cpu")

# Observers per native call when the input must be copied (strided, broadcast, another
# dtype): the copy is made a chunk at a time instead of whole (a broadcast of 10^9 points is
# 24 GB copied for one point's worth of data).
_CHUNK = 1 << 20


def _backend(backend: Any) -> str:
    if not isinstance(backend, str):
        raise TypeError(
            f"backend must be one of 'auto', 'gpu', 'cpu'; got {type(backend).__name__} {backend!r}"
        )
    if backend not in _BACKENDS:  # the CLI's words for --backend
        raise ValueError(f"invalid value {backend!r} for backend [possible values: auto, gpu, cpu]")
    return backend


def _device(device: Any) -> "Device | None":
    if device is not None and not isinstance(device, Device):
        raise TypeError(
            f"device must be a magswarm.Device or None; got {type(device).__name__} "
            f"{device!r} (backend='gpu' chooses the GPU)"
        )
    return device


def _count(value: Any, what: str, low: int = 0, high: int = 2**64 - 1) -> int:
    """A whole number from ``low`` to ``high``: ints and numpy integers only (a float such as
    2.7 would be truncated, a bool taken as 0 or 1)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{what} must be a whole number; got {type(value).__name__} {value!r}")
    v = int(value)
    if not low <= v <= high:
        raise ValueError(f"{what} must be from {low} to {high}; got {v}")
    return v


def _resolution(resolution: Any) -> "tuple[int, int]":
    try:
        parts = tuple(resolution)
    except TypeError:
        raise TypeError(f"resolution must be (nu, nv), two whole numbers; got {resolution!r}") from None
    if len(parts) != 2:
        raise ValueError(f"resolution must be (nu, nv); got {resolution!r}")
    return tuple(_count(n, f"resolution[{i}]", 1, 2**32) for i, n in enumerate(parts))


def _observers(observers: Any) -> "tuple[np.ndarray, tuple[int, ...]]":
    """The observers as a float64 array of shape (..., 3), not yet copied where the input is
    already float64 (a broadcast or strided view stays a view), and its leading shape."""
    try:
        obs = np.asarray(observers, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"observers must be numbers of shape (..., 3), metres: {e}") from None
    if obs.ndim == 0 or obs.shape[-1] != 3:
        raise ValueError(
            f"observers must have shape (..., 3) (x, y, z in metres); got shape {obs.shape}"
        )
    return obs, obs.shape[:-1]


def _check_memory(observers: Any, jacobian: bool, backend: str) -> None:
    """MemoryError, with the estimate, before any copy of an array input or any result."""
    shape = getattr(observers, "shape", None)
    if shape is None or len(shape) == 0:
        return  # lists and scalars: converted by numpy first (the caller already holds them)
    n = 1
    for k in shape[:-1]:
        n *= int(k)
    # A float64 array whose leading dimensions flatten without a copy (any 2-D or C-contiguous
    # one) is read in place; another dtype (numpy converts it whole) or a strided array of more
    # dimensions (whose flattening may copy it) is counted as copied.
    flags = getattr(observers, "flags", None)
    strided = len(shape) > 2 and flags is not None and not flags.c_contiguous
    copied = getattr(observers, "dtype", None) != np.float64 or strided
    _native.check_field_memory(n, jacobian, backend, copied)


def _notes(result: dict, stacklevel: int = 3) -> dict:
    """Shows the engine's notes (a fallback to the CPU path) as warnings at the user's call."""
    for n in result.pop("notes", []):
        warnings.warn(n, RuntimeWarning, stacklevel=stacklevel)
    return result


def _field(sources, observers, backend, device, jacobian) -> dict:
    backend, device = _backend(backend), _device(device)
    magnets = _magnets(sources)
    _check_memory(observers, jacobian, backend)
    obs, lead = _observers(observers)
    flat = obs.reshape(-1, 3)  # a view where the strides allow (a 2-D array always)
    if flat.flags.c_contiguous:
        r = _native.field(magnets, flat, backend, device, jacobian)
    else:
        r = _field_in_chunks(magnets, flat, backend, device, jacobian)
    r = _notes(r, stacklevel=4)
    r["B"] = r["B"].reshape(lead + (3,))
    if jacobian:
        r["J"] = r["J"].reshape(lead + (3, 3))
    return r


def _field_in_chunks(magnets, flat, backend, device, jacobian) -> dict:
    """The field at a strided (n, 3) view, copied and evaluated a chunk at a time into
    results allocated once: the values are those of one call (every point is evaluated on its
    own, on either engine)."""
    n = flat.shape[0]
    first = None
    for a in range(0, max(n, 1), _CHUNK):
        part = np.ascontiguousarray(flat[a : a + _CHUNK])
        r = _native.field(magnets, part, backend, device, jacobian)
        if first is None:
            first = dict(r)
            first["B"] = np.empty((n, 3), dtype=r["B"].dtype)
            if jacobian:
                first["J"] = np.empty((n, 3, 3), dtype=r["J"].dtype)
        first["B"][a : a + part.shape[0]] = r["B"]
        if jacobian:
            first["J"][a : a + part.shape[0]] = r["J"]
    return first


def getB(
    sources: Sources,
    observers: Any,
    backend: str = "auto",
    device: "Device | None" = None,
) -> np.ndarray:
    """B (tesla) of ``sources`` at ``observers`` (any array-like of shape (..., 3), metres, in
    the sources' frame); the result has shape (..., 3).

    ``sources``: a Cuboid, Actuator, Scene, magpylib Cuboid or Collection, or a list of
    these; their fields add. ``backend``: "auto", "gpu" or "cpu"; float64 from the CPU path,
    float32 from the GPU path (its B-only kernel, faster than B with the Jacobian:
    docs/benchmarks.md, ``field-b-only`` against ``field``). ``device``: a :class:`Device` (default: the process's, opened on first use). On
    a magnet's edge or corner B is infinite and returned as NaN; inside a magnet B includes J
    (docs/physics.md). Non-finite observers raise ``ValueError``.
    """
    return _field(sources, observers, backend, device, False)["B"]


def getJ(
    sources: Sources,
    observers: Any,
    backend: str = "auto",
    device: "Device | None" = None,
) -> np.ndarray:
    """The Jacobian of B, shape (..., 3, 3) with ``J[..., a, b] = dB_a/dx_b`` (T/m), at
    ``observers`` (shape (..., 3), metres). Arguments and dtypes as for :func:`getB`; the
    Jacobian is analytic (closed form, no finite differences: docs/physics.md)."""
    return _field(sources, observers, backend, device, True)["J"]


_PLANES = {
    "xz": ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "xy": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "yz": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}


def field_map(
    sources: Sources,
    plane: str = "xz",
    offset: float = 0.0,
    u_range: "tuple[float, float]" = (-0.03, 0.03),
    v_range: "tuple[float, float]" = (0.02, 0.10),
    resolution: "tuple[int, int]" = (512, 512),
    quantities: Sequence[str] = ("b",),
    origin: Any = None,
    u_axis: Any = None,
    v_axis: Any = None,
    robot_radius: float = 250e-6,
    robot_ms: float = 1.0e6,
    backend: str = "auto",
    device: "Device | None" = None,
) -> dict:
    """The channels of a plane map, as ``magswarm field`` computes them (same defaults: the
    paper's Fig. 2 window of the xz-plane, x in [-3, 3] cm, z in [2, 10] cm).

    The plane is a coordinate plane (``plane`` = "xz", "xy" or "yz" at ``offset`` along its
    normal) or, with all of ``origin``, ``u_axis`` and ``v_axis``, any plane. Samples sit at
    pixel centres of a ``resolution = (nu, nv)`` grid. ``quantities``: any of "b",
    "jacobian", "grad", "force" (the force on a saturated sphere of ``robot_radius`` m and
    magnetisation ``robot_ms`` A/m, aligned with B).

    Returns a dict of arrays indexed ``[j, i]`` (v index first, v increasing with j: use
    ``origin="lower"`` with matplotlib's imshow): "B" (nv, nu, 3), "Bmag" (nv, nu), "J"
    (nv, nu, 3, 3), "gradBmag" (nv, nu, 3), "F" (nv, nu, 3) as asked, "u" (nu,) and "v"
    (nv,) the pixel-centre coordinates, "points" (nv, nu, 3), and "backend", "adapter",
    "precision".
    """
    given = [a is not None for a in (origin, u_axis, v_axis)]
    if any(given):
        if not all(given):
            raise ValueError("a custom plane needs all of origin, u_axis and v_axis")
        o, u, v = origin, u_axis, v_axis
    else:
        if plane not in _PLANES:
            raise ValueError(f"plane must be 'xz', 'xy' or 'yz'; got {plane!r}")
        normal, u, v = _PLANES[plane]
        o = [offset * c for c in normal]
    res = _resolution(resolution)
    backend, device = _backend(backend), _device(device)
    if isinstance(quantities, str):
        quantities = quantities.split(",")
    r = _native.field_map(
        _magnets(sources),
        _vec(o, 3, "origin").tolist(),
        _vec(u, 3, "u_axis").tolist(),
        _vec(v, 3, "v_axis").tolist(),
        tuple(_vec(u_range, 2, "u_range").tolist()),
        tuple(_vec(v_range, 2, "v_range").tolist()),
        res,
        [str(q) for q in quantities],
        float(robot_radius),
        float(robot_ms),
        backend,
        device,
    )
    return _notes(r)


def _scene(scene: Any) -> "_native.Scene":
    if isinstance(scene, Scene):
        return scene._native
    if isinstance(scene, _native.Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        return Scene.from_toml(scene)._native
    raise TypeError(f"scene must be a magswarm.Scene or a path; got {type(scene).__name__}")


def swarm(
    scene: Any,
    duration: "float | None" = None,
    seed: "int | None" = None,
    backend: str = "auto",
    device: "Device | None" = None,
) -> dict:
    """Runs the scene's robots (eq. 20 in the actuator's field, confined to the workspace), as
    ``magswarm swarm`` does, for ``duration`` s (default ``simulation.duration``).

    Returns a dict: "t" (frames,) s, one frame every ``simulation.output_interval``;
    "positions" and "velocities" (frames, robots, 3) in the actuator frame (m, m/s, float64;
    the GPU integrates in float32); "converged" (robots,) bool and "t_converge" (robots,) s
    (NaN where not converged) at the end; "convergence_point" (3,) or None; "backend" (the
    engine it really ran on: ``auto`` falls back to the CPU path when the GPU refuses the
    swarm), "adapter", "precision", "field_evaluation", "dt", "seed".
    """
    if seed is not None:
        seed = _count(seed, "seed")
    r = _native.swarm(_scene(scene), duration, seed, _backend(backend), _device(device))
    return _notes(r)


def basin(
    scene: Any,
    resolution: "tuple[int, int]" = (64, 64),
    duration: "float | None" = None,
    tolerance: "float | None" = None,
    population: int = 0,
    backend: str = "auto",
    device: "Device | None" = None,
) -> dict:
    """The convergence basin (paper Fig. 4, 15), as ``magswarm basin`` computes it: a robot of
    ``[[robots]]`` entry ``population`` at the centre of every valid cell of a
    ``resolution = (nu, nv)`` grid over the workspace, run for ``duration`` s.

    Returns a dict of arrays indexed ``[j, i]`` (v index first): "converged" (nv, nu) 0/1
    (NaN outside the workspace), "t_converge" (nv, nu) s (NaN: never), "final_positions"
    (nv, nu, 3) m; "u" (nu,), "v" (nv,) cell centres in plane coordinates; counts
    "cells_in_workspace", "cells_converged", "cell_area" (m^2),
    "largest_converging_disc_radius" (m, None when every cell converged),
    "convergence_point"; and "backend", "adapter", "precision".
    """
    res = _resolution(resolution)
    population = _count(population, "population", 0, 2**32)
    backend, device = _backend(backend), _device(device)
    r = _native.basin(_scene(scene), res, duration, tolerance, population, backend, device)
    return _notes(r)
