"""Shared helpers of the Python package's tests: magnets drawn at random (fresh every run; the
seed is printed so that a failure can be replayed with MAGSWARM_TEST_SEED) and the GPU gate
(CI sets MAGSWARM_REQUIRE_GPU=1: no adapter is then a failure, not a skip)."""

import os
import secrets

import numpy as np
import pytest

import magswarm


def pytest_report_header(config):
    return f"magswarm {magswarm.__version__}; random seed {SEED} (MAGSWARM_TEST_SEED to replay)"


SEED = int(os.environ.get("MAGSWARM_TEST_SEED", secrets.randbits(32)))


@pytest.fixture
def rng(request):
    # One stream per test, derived from the run's seed and the test's name.
    h = sum(ord(c) * (i + 1) for i, c in enumerate(request.node.name))
    # Shown with the failure (captured output): rerun with MAGSWARM_TEST_SEED to replay.
    print(f"random seed {SEED} (MAGSWARM_TEST_SEED={SEED} replays this run)")
    return np.random.default_rng([SEED, h])


_device = None


@pytest.fixture(scope="session")
def device():
    """The GPU, or a loud skip (a failure where MAGSWARM_REQUIRE_GPU=1)."""
    global _device
    if _device is None:
        try:
            _device = magswarm.Device()
        except magswarm.DeviceError as e:
            if os.environ.get("MAGSWARM_REQUIRE_GPU") == "1":
                pytest.fail(f"MAGSWARM_REQUIRE_GPU=1 but no GPU adapter: {e}")
            print(f"\nSKIPPED GPU TEST: no GPU adapter ({e})")
            pytest.skip(f"no GPU adapter: {e}")
    return _device


def random_rotation(rng):
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(rng.normal(size=4))


def random_magpylib_cuboids(rng, n):
    """n magpylib Cuboids of random size (2-30 mm edges), polarization (up to 1.5 T),
    position (within 5 cm) and orientation."""
    import magpylib as magpy

    return [
        magpy.magnet.Cuboid(
            dimension=rng.uniform(0.002, 0.03, 3),
            polarization=rng.uniform(-1.5, 1.5, 3) / np.sqrt(3),
            position=rng.uniform(-0.05, 0.05, 3),
            orientation=random_rotation(rng),
        )
        for _ in range(n)
    ]


def points_around(rng, cuboids, n, near=1.5, far=8.0):
    """n points at `near` to `far` largest edges from the centre of random magnets of
    `cuboids`, and at least 1.2 largest edges from every magnet's centre (outside its
    circumscribed sphere, a third of an edge from its surface, so that central differences
    with steps of 1e-4 edges stay accurate). The closed form is accurate to 3e-11 there, for
    magpylib and magswarm alike (docs/physics.md)."""
    out = []
    while len(out) < n:
        c = cuboids[rng.integers(len(cuboids))]
        size = float(np.max(c.dimension))
        d = rng.normal(size=3)
        p = np.asarray(c.position) + d / np.linalg.norm(d) * size * rng.uniform(near, far)
        clear = all(
            np.linalg.norm(p - np.asarray(m.position)) >= 1.2 * float(np.max(m.dimension)) for m in cuboids
        )
        if clear:
            out.append(p)
    return np.array(out)


def sum_of_magnitudes(cuboids, points):
    """sum_i |B_i| over the magnets: the scale against which a superposed field's error is
    measured (the magnets' fields may cancel; that is no error of the evaluation)."""
    return sum(np.linalg.norm(c.getB(points), axis=-1) for c in cuboids)
