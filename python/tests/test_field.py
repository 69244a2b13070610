"""getB and getJ against magpylib (an independent implementation of the same closed form) and
against central differences of magpylib's B, on fresh random magnets and points."""

import numpy as np
import pytest

import magswarm
from conftest import points_around, random_magpylib_cuboids, sum_of_magnitudes

magpy = pytest.importorskip("magpylib")


def test_getB_cpu_matches_magpylib_to_1e9(rng):
    # Single magnets and collections of up to 4; points 1.5-8 sizes away, where both
    # closed forms are good to 3e-11 (docs/physics.md): 1e-9 leaves a margin of 30.
    worst = 0.0
    for _ in range(20):
        cubes = random_magpylib_cuboids(rng, int(rng.integers(1, 5)))
        pts = points_around(rng, cubes, 50)
        coll = magpy.Collection(*cubes)
        want = coll.getB(pts)
        got = magswarm.getB(magswarm.from_magpylib(coll), pts, backend="cpu")
        assert got.dtype == np.float64 and got.shape == want.shape
        err = np.linalg.norm(got - want, axis=-1) / sum_of_magnitudes(cubes, pts)
        worst = max(worst, float(err.max()))
    print(f"worst relative error of B against magpylib (CPU): {worst:.2e}")
    assert worst < 1e-9


def test_getB_gpu_matches_magpylib_to_float32_tolerance(rng, device):
    # float32 kernel: B within 2e-4 of the sum of the magnets' magnitudes in the near field
    # (the bound tests/engine_layer.rs and tests/gpu_field/ justify for the kernel). Over 300
    # random sets drawn as here (seeds 0-299 of numpy.random.default_rng, 100 points each) the
    # worst was 1.07e-4, the 99th percentile 3.9e-5.
    worst = 0.0
    for _ in range(10):
        cubes = random_magpylib_cuboids(rng, int(rng.integers(1, 5)))
        pts = points_around(rng, cubes, 100)
        want = magpy.Collection(*cubes).getB(pts)
        got = magswarm.getB(cubes, pts, backend="gpu", device=device)
        assert got.dtype == np.float32
        err = np.linalg.norm(got - want, axis=-1) / sum_of_magnitudes(cubes, pts)
        worst = max(worst, float(err.max()))
    print(f"worst relative error of B against magpylib (GPU): {worst:.2e}")
    assert worst < 2e-4


def central_difference(collection, pts, h):
    cols = []
    for b in range(3):
        e = np.zeros(3)
        e[b] = h
        cols.append((collection.getB(pts + e) - collection.getB(pts - e)) / (2 * h))
    return np.stack(cols, axis=-1)  # [..., a, b] = dB_a/dx_b


def richardson_jacobian(collection, pts, h):
    """Central differences at steps h and 2h, extrapolated: (4 D(h) - D(2h)) / 3 cancels the
    h^2 term, leaving O(h^4), so a step large enough to keep magpylib's rounding noise small
    (it is divided by h) is also accurate."""
    return (4 * central_difference(collection, pts, h) - central_difference(collection, pts, 2 * h)) / 3


def test_getJ_matches_central_differences_of_magpylib(rng):
    # h = 1e-3 of the smallest magnet's largest edge. Plain central differences with h = 1e-4
    # missed by up to 1.2e-6 (one CI run): truncation near a magnet and rounding far from a
    # small one. Extrapolated, the worst over 300 random sets drawn as here was 1.2e-7 (seeds
    # 0-299 of numpy.random.default_rng): 1e-6 keeps a margin of 8.
    worst = 0.0
    for _ in range(10):
        cubes = random_magpylib_cuboids(rng, int(rng.integers(1, 4)))
        coll = magpy.Collection(*cubes)
        pts = points_around(rng, cubes, 40)
        h = 1e-3 * float(min(np.max(c.dimension) for c in cubes))
        want = richardson_jacobian(coll, pts, h)
        got = magswarm.getJ(coll, pts, backend="cpu")
        assert got.shape == (40, 3, 3) and got.dtype == np.float64
        scale = sum(np.linalg.norm(magswarm.getJ(c, pts, backend="cpu"), axis=(1, 2)) for c in cubes)
        err = np.linalg.norm(got - want, axis=(1, 2)) / scale
        worst = max(worst, float(err.max()))
        # div B = 0 and curl B = 0 outside the magnets: J is symmetric and traceless.
        assert np.allclose(np.trace(got, axis1=1, axis2=2), 0, atol=1e-9 * scale.max())
        assert np.allclose(got, got.transpose(0, 2, 1), atol=1e-9 * scale.max())
    print(f"worst relative error of J against extrapolated central differences: {worst:.2e}")
    assert worst < 1e-6


def test_getJ_gpu_agrees_with_cpu(rng, device):
    # J within 1e-3 of the sum of the magnets' Jacobian norms (the float32 near-field bound).
    cubes = random_magpylib_cuboids(rng, 4)
    pts = points_around(rng, cubes, 300)
    cpu = magswarm.getJ(cubes, pts, backend="cpu")
    gpu = magswarm.getJ(cubes, pts, backend="gpu", device=device)
    assert gpu.dtype == np.float32
    scale = sum(np.linalg.norm(magswarm.getJ(c, pts, backend="cpu"), axis=(1, 2)) for c in cubes)
    err = np.linalg.norm(gpu - cpu, axis=(1, 2)) / scale
    print(f"worst relative error of J, GPU against CPU: {err.max():.2e}")
    assert err.max() < 1e-3


def test_from_magpylib_on_moved_rotated_nested_collections(rng):
    # Poses are magpylib's global ones after moving and rotating a collection and a nested
    # one: the converted actuator's field is magpylib's field of the whole.
    cubes = random_magpylib_cuboids(rng, 5)
    inner = magpy.Collection(*cubes[:2])
    inner.rotate_from_angax(rng.uniform(0, 360), rng.normal(size=3), anchor=rng.uniform(-0.02, 0.02, 3))
    outer = magpy.Collection(inner, *cubes[2:])
    outer.move(rng.uniform(-0.03, 0.03, 3))
    outer.rotate_from_angax(rng.uniform(0, 360), rng.normal(size=3), anchor=0)
    act = magswarm.from_magpylib(outer)
    assert len(act) == 5
    pts = points_around(rng, cubes, 100)
    want = outer.getB(pts)
    got = magswarm.getB(act, pts, backend="cpu")
    err = np.linalg.norm(got - want, axis=-1) / sum_of_magnitudes(cubes, pts)
    assert err.max() < 1e-9, err.max()


def test_cuboid_orientation_as_rotation_or_quaternion(rng):
    from scipy.spatial.transform import Rotation

    r = Rotation.from_quat(rng.normal(size=4))
    a = magswarm.Cuboid((0.01, 0.02, 0.005), (0.3, -0.4, 1.0), (0.01, 0, -0.02), r)
    b = magswarm.Cuboid((0.01, 0.02, 0.005), (0.3, -0.4, 1.0), (0.01, 0, -0.02), r.as_quat())
    m = magpy.magnet.Cuboid(
        dimension=(0.01, 0.02, 0.005), polarization=(0.3, -0.4, 1.0), position=(0.01, 0, -0.02), orientation=r
    )
    pts = points_around(rng, [m], 20)
    assert np.array_equal(magswarm.getB(a, pts, backend="cpu"), magswarm.getB(b, pts, backend="cpu"))
    assert np.allclose(magswarm.getB(a, pts, backend="cpu"), m.getB(pts), rtol=1e-9, atol=0)


@pytest.mark.parametrize("shape", [(3,), (7, 3), (2, 5, 3), (0, 3)])
def test_shapes_follow_the_observers(shape, rng):
    src = magswarm.Scene.default()
    obs = rng.uniform(-0.02, 0.02, shape) + np.array([0.0, 0.0, 0.06])
    B = magswarm.getB(src, obs, backend="cpu")
    J = magswarm.getJ(src, obs, backend="cpu")
    assert B.shape == shape and J.shape == shape[:-1] + (3, 3)
    flat = magswarm.getB(src, obs.reshape(-1, 3), backend="cpu")
    assert np.array_equal(B.reshape(-1, 3), flat)
    # A nested list is an array-like too.
    if obs.size:
        assert np.array_equal(magswarm.getB(src, obs.tolist(), backend="cpu"), B)


def test_the_paper_convergence_point_field():
    # The default scene's convergence point (README: z = 5.9047 cm, |B| = 0.227579 mT): B is
    # along x there and, being a maximum of |B| within the xz-plane, grad |B| has no in-plane
    # component (J^T B / |B|, x and z).
    p = [0.0, 0.0, 0.059047]
    B = magswarm.getB(magswarm.Scene.default(), p, backend="cpu")
    J = magswarm.getJ(magswarm.Scene.default(), p, backend="cpu")
    assert abs(np.linalg.norm(B) - 0.227579e-3) < 1e-9
    grad = J.T @ B / np.linalg.norm(B)
    assert abs(grad[0]) < 1e-6 and abs(grad[2]) < 1e-5
