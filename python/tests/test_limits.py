"""Calls bounded before they start: MemoryError with the estimate instead of an abort,
broadcast inputs not copied whole, size estimates that cannot wrap, float32-unrepresentable
inputs kept off the GPU path, and conversion errors that name their argument."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import magswarm

SCENE = magswarm.Scene.default()


def _limited(code: str, limit_bytes: int = 6_000_000_000) -> subprocess.CompletedProcess:
    """Runs ``code`` in a fresh interpreter whose address space is limited (as ``ulimit -v``)."""
    prelude = textwrap.dedent(
        f"""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, ({limit_bytes}, {limit_bytes}))
        import numpy as np, magswarm
        """
    )
    return subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize("call", ["getB", "getJ"])
@pytest.mark.parametrize("backend", ["cpu", "auto"])
def test_huge_point_sets_raise_memory_error_and_the_interpreter_survives(call, backend):
    r = _limited(
        f"""
        obs = np.zeros((10**8, 3))
        try:
            magswarm.{call}(magswarm.Scene.default(), obs, backend="{backend}")
        except MemoryError as e:
            print("MemoryError:", e)
        print("survived")
        """
    )
    assert r.returncode == 0, r.stderr
    assert "MemoryError:" in r.stdout and "observers" in r.stdout, r.stdout + r.stderr
    assert "survived" in r.stdout


def test_a_broadcast_of_a_billion_points_is_refused_before_any_copy():
    r = _limited(
        """
        import time
        obs = np.broadcast_to([0.0, 0.0, 0.05], (10**9, 3))
        t = time.time()
        try:
            magswarm.getB(magswarm.Scene.default(), obs, backend="cpu")
        except MemoryError as e:
            print("MemoryError:", e)
        print("seconds", time.time() - t)
        """
    )
    assert r.returncode == 0, r.stderr
    assert "MemoryError:" in r.stdout, r.stdout + r.stderr
    # Refused from the shape alone (the copy it once made took half a minute and was killed).
    assert float(r.stdout.split("seconds")[1]) < 10.0, r.stdout


def test_a_broadcast_view_gives_the_values_of_its_copy(rng):
    p = rng.uniform(-0.02, 0.02, 3) + [0.0, 0.0, 0.05]
    view = np.broadcast_to(p, (1000, 3))
    strided = np.repeat(p[None, :], 2000, axis=0)[::2]
    for backend in ["cpu", "auto"]:
        ref = magswarm.getJ(SCENE, np.ascontiguousarray(view), backend=backend)
        for obs in (view, strided):
            got = magswarm.getJ(SCENE, obs, backend=backend)
            assert got.dtype == ref.dtype and np.array_equal(got, ref)


def test_the_swarm_frame_count_cannot_wrap():
    text = open(
        os.path.join(os.path.dirname(__file__), "..", "..", "scenes", "paper_actuator.toml")
    ).read()
    assert "output_interval = " in text
    import re

    text = re.sub(r"output_interval = [0-9.e-]+", "output_interval = 1e-3", text)
    scene = magswarm.Scene.from_str(text)
    with pytest.raises(ValueError, match=r"duration = 20000000000000000 s gives 2.000e19 steps .* at most 4294967295 steps"):
        magswarm.swarm(scene, duration=2e16, backend="cpu")


def _cube(edge, at=(0.0, 0.0, 0.0)):
    return magswarm.Cuboid(dimension=[edge] * 3, polarization=[0.0, 0.0, 1.0], position=at)


def test_inputs_float32_cannot_represent_never_give_nan_on_the_gpu_path(device):
    cases = [
        (_cube(1e-300), [[0.0, 0.0, 0.05]]),
        (_cube(0.01), [[0.0, 0.0, 1e200]]),
        (_cube(0.01), [[0.0, 0.0, 1e10]]),
    ]
    for src, obs in cases:
        cpu = magswarm.getB(src, obs, backend="cpu")
        with pytest.warns(RuntimeWarning, match="float32 GPU path"):
            auto = magswarm.getB(src, obs, backend="auto")
        assert not np.isnan(auto).any()
        assert auto.dtype == np.float64 and np.array_equal(auto, cpu)
        with pytest.raises(ValueError, match="sources and observers: .*float32"):
            magswarm.getB(src, obs, backend="gpu")
    # The field's own sizes stay on the GPU.
    assert magswarm.getB(_cube(0.01), [[0.0, 0.0, 0.05]], backend="gpu").dtype == np.float32


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: magswarm.field_map(SCENE, resolution=(-1, 4), backend="cpu"), ValueError, "resolution[0]"),
        (lambda: magswarm.field_map(SCENE, resolution=(2.7, 3.9), backend="cpu"), TypeError, "resolution[0]"),
        (lambda: magswarm.field_map(SCENE, resolution=(float("nan"), 4), backend="cpu"), TypeError, "resolution[0]"),
        (lambda: magswarm.field_map(SCENE, resolution=(True, 4), backend="cpu"), TypeError, "resolution[0]"),
        (lambda: magswarm.basin(SCENE, resolution=(4, -4), backend="cpu"), ValueError, "resolution[1]"),
        (lambda: magswarm.basin(SCENE, resolution=(4, 4), population=-1, backend="cpu"), ValueError, "population"),
        (lambda: magswarm.swarm(SCENE, duration=0.01, seed=-1, backend="cpu"), ValueError, "seed"),
        (lambda: magswarm.swarm(SCENE, duration=0.01, seed=True, backend="cpu"), TypeError, "seed"),
        (lambda: magswarm.getB(SCENE, [0, 0, 0.05], backend=None), TypeError, "backend"),
        (lambda: magswarm.getB(SCENE, [0, 0, 0.05], device="gpu"), TypeError, "device"),
        (lambda: magswarm.swarm(SCENE, duration=0.01, backend=None), TypeError, "backend"),
    ],
)
def test_conversion_errors_name_their_argument(call, error, words):
    with pytest.raises(error) as e:
        call()
    assert words in str(e.value), str(e.value)
