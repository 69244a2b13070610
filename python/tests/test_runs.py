"""field_map, swarm and basin from Python: physical checks of what they return, and the
GIL released while magswarm computes."""

import threading
import time

import numpy as np
import pytest

import magswarm

SCENE = magswarm.Scene.default()


def test_field_map_channels_agree_with_getB_getJ_and_each_other():
    m = magswarm.field_map(SCENE, resolution=(9, 7), quantities="b,jacobian,grad,force", backend="cpu")
    assert m["B"].shape == (7, 9, 3) and m["J"].shape == (7, 9, 3, 3) and m["Bmag"].shape == (7, 9)
    # Pixel centres of the default window (x in [-3, 3] cm, z in [2, 10] cm), v increasing.
    assert np.allclose(m["u"], -0.03 + (np.arange(9) + 0.5) * 0.06 / 9)
    assert np.allclose(m["v"], 0.02 + (np.arange(7) + 0.5) * 0.08 / 7)
    assert np.allclose(m["points"][..., 2], m["v"][:, None]) and np.allclose(m["points"][..., 1], 0)
    pts = m["points"].reshape(-1, 3)
    assert np.array_equal(m["B"].reshape(-1, 3), magswarm.getB(SCENE, pts, backend="cpu"))
    assert np.array_equal(m["J"].reshape(-1, 3, 3), magswarm.getJ(SCENE, pts, backend="cpu"))
    B, J = m["B"], m["J"]
    grad = np.einsum("jiab,jia->jib", J, B) / np.linalg.norm(B, axis=-1)[..., None]
    assert np.allclose(m["gradBmag"], grad, rtol=1e-12, atol=0)
    # A saturated sphere aligned with B: F = V Ms grad |B| (DESIGN.md's force law).
    V = 4 / 3 * np.pi * 250e-6**3
    assert np.allclose(m["F"], V * 1.0e6 * grad, rtol=1e-12, atol=0)


def test_field_map_gpu_is_float32_and_close(device):
    cpu = magswarm.field_map(SCENE, resolution=(16, 12), quantities=("b", "force"), backend="cpu")
    gpu = magswarm.field_map(SCENE, resolution=(16, 12), quantities=("b", "force"), device=device)
    assert gpu["B"].dtype == np.float32 and gpu["precision"] == "f32" and cpu["precision"] == "f64"
    assert np.abs(gpu["Bmag"] - cpu["Bmag"]).max() < 2e-4 * cpu["Bmag"].max() * 4


def test_field_map_gpu_of_b_alone_matches_getB(device):
    # quantities="b" runs the B-only kernel; getB on the map's own points runs the same kernel,
    # so the two agree to the bit, and both hold the float32 tolerance against the CPU map
    # (2e-4 of the largest |B| of the map: the magnets' fields cancel in the plane).
    gpu = magswarm.field_map(SCENE, resolution=(16, 12), quantities="b", device=device)
    cpu = magswarm.field_map(SCENE, resolution=(16, 12), quantities="b", backend="cpu")
    assert set(gpu) >= {"B", "Bmag", "u", "v", "points"} and "J" not in gpu
    b = magswarm.getB(SCENE, gpu["points"], device=device)
    assert np.array_equal(gpu["B"], b)
    assert np.abs(gpu["B"] - cpu["B"]).max() < 2e-4 * cpu["Bmag"].max()


def test_custom_plane_equals_the_coordinate_plane():
    a = magswarm.field_map(SCENE, plane="xy", offset=0.05, resolution=(5, 4), backend="cpu")
    b = magswarm.field_map(SCENE, origin=(0, 0, 0.05), u_axis=(2, 0, 0), v_axis=(0, 3, 0), resolution=(5, 4), backend="cpu")
    assert np.array_equal(a["B"], b["B"])


def test_swarm_starts_in_the_workspace_and_converges_to_the_point():
    r = magswarm.swarm(SCENE, duration=10.0, backend="cpu")
    n = SCENE.robot_count
    assert r["positions"].shape[1:] == (n, 3) and r["t"][0] == 0.0
    assert r["positions"].shape[0] == len(r["t"]) >= 2
    # The workspace is the xz-plane at y = 0 (2D dynamics): every robot stays in it.
    assert np.abs(r["positions"][..., 1]).max() < 1e-12
    cp = np.array(r["convergence_point"])
    assert abs(cp[2] - 0.059047) < 1e-6
    # The default scene's whole workspace converges within 10 s (scenes/optimized_actuator.toml).
    assert r["converged"].all()
    final = r["positions"][-1]
    assert np.linalg.norm(final - cp, axis=1).max() <= r["tolerance"]
    assert np.all(r["t_converge"] <= 10.0)


def test_swarm_is_reproducible_for_a_seed():
    a = magswarm.swarm(SCENE, duration=0.2, seed=7, backend="cpu")
    b = magswarm.swarm(SCENE, duration=0.2, seed=7, backend="cpu")
    assert np.array_equal(a["positions"], b["positions"])


def test_basin_of_the_default_scene_is_the_whole_workspace():
    r = magswarm.basin(SCENE, resolution=(12, 8), backend="cpu")
    assert r["converged"].shape == (8, 12)
    valid = ~np.isnan(r["converged"])
    assert valid.sum() == r["cells_in_workspace"] > 0
    assert r["cells_converged"] == r["cells_in_workspace"] and r["whole_workspace_converges"]
    cp = np.array(r["convergence_point"])
    ends = r["final_positions"][valid]
    assert np.linalg.norm(ends - cp, axis=1).max() <= r["tolerance"]


def test_swarm_on_the_gpu(device):
    r = magswarm.swarm(SCENE, duration=0.5, backend="gpu", device=device)
    assert r["backend"] == "gpu" and r["precision"] == "f32"
    c = magswarm.swarm(SCENE, duration=0.5, backend="cpu")
    # Same starts (stored in float32 on the GPU: 4 nm at 7 cm); after 0.5 s the float32 and
    # f64 integrations agree to well under a robot radius (250 um).
    assert np.abs(r["positions"][0] - c["positions"][0]).max() < 1e-8
    assert np.abs(r["positions"][-1] - c["positions"][-1]).max() < 25e-6


def test_the_gil_is_released_while_magswarm_computes():
    # A Python thread keeps running while another is inside getB: with the GIL held it could
    # not take a single step until the call returned.
    pts = np.random.default_rng(1).uniform(-0.02, 0.02, (1_500_000, 3)) + [0, 0, 0.06]
    window = {}

    def work():
        window["start"] = time.perf_counter()
        magswarm.getB(SCENE, pts, backend="cpu")
        window["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    t.join()
    start, end = window["start"], window["end"]
    assert end - start > 0.05, "the call was too short to tell"
    inside = [x for x in ticks if start + 0.01 < x < end - 0.01]
    assert len(inside) >= 5, f"{len(inside)} ticks of the other thread in a {end - start:.3f} s call"
