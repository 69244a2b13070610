"""Bad inputs raise clear errors, in the CLI's words, and nothing else happens."""

import os
import subprocess
import sys

import numpy as np
import pytest

import magswarm

magpy = pytest.importorskip("magpylib")

SCENE = magswarm.Scene.default()


def test_wrong_last_dimension():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\).*\(4, 2\)"):
        magswarm.getB(SCENE, np.zeros((4, 2)), backend="cpu")
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        magswarm.getJ(SCENE, 1.0, backend="cpu")


def test_non_finite_observers_are_refused_naming_the_row():
    pts = np.zeros((5, 3)) + 0.05
    pts[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"observers\[3\].*y = NaN is not finite"):
        magswarm.getB(SCENE, pts, backend="cpu")
    pts[3, 1] = np.inf
    with pytest.raises(ValueError, match=r"y = inf is not finite"):
        magswarm.getJ(SCENE, pts, backend="cpu")


def test_non_numeric_observers():
    with pytest.raises(TypeError, match="observers must be numbers"):
        magswarm.getB(SCENE, [["a", "b", "c"]], backend="cpu")


def test_unknown_backend():
    with pytest.raises(ValueError, match=r"invalid value 'cuda' for backend \[possible values: auto, gpu, cpu\]"):
        magswarm.getB(SCENE, [0, 0, 0.05], backend="cuda")


def test_other_magpylib_classes_are_type_errors():
    cyl = magpy.magnet.Cylinder(dimension=(0.01, 0.01), polarization=(0, 0, 1))
    with pytest.raises(TypeError, match="Cylinder is not supported"):
        magswarm.from_magpylib(cyl)
    coll = magpy.Collection(
        magpy.magnet.Cuboid(dimension=(0.01, 0.01, 0.01), polarization=(0, 0, 1)),
        magpy.magnet.Sphere(diameter=0.01, polarization=(0, 0, 1)),
    )
    with pytest.raises(TypeError, match="source 1 of the Collection is a magpylib Sphere"):
        magswarm.from_magpylib(coll)
    with pytest.raises(TypeError, match="Cylinder is not supported"):
        magswarm.getB(cyl, [0, 0, 0.05], backend="cpu")
    with pytest.raises(TypeError, match="from_magpylib takes a magpylib"):
        magswarm.from_magpylib("cube")
    with pytest.raises(TypeError, match="is not a source"):
        magswarm.getB(42, [0, 0, 0.05])


def test_magpylib_paths_are_refused():
    c = magpy.magnet.Cuboid(
        dimension=(0.01, 0.01, 0.01), polarization=(0, 0, 1), position=[(0, 0, 0), (0, 0, 0.01)]
    )
    with pytest.raises(ValueError, match="path of 2 poses"):
        magswarm.from_magpylib(c)


def test_bad_magnets_name_the_value():
    with pytest.raises(ValueError, match=r"dimension\[1\] is -0.01; a magnet's edge length must be positive"):
        magswarm.Cuboid((0.01, -0.01, 0.01), (0, 0, 1))
    with pytest.raises(ValueError, match="at most 100 T"):
        magswarm.Cuboid((0.01, 0.01, 0.01), (0, 0, 1e3))
    with pytest.raises(ValueError, match="must have a non-zero norm"):
        magswarm.Cuboid((0.01, 0.01, 0.01), (0, 0, 1), orientation=(0, 0, 0, 0))
    with pytest.raises(ValueError, match=r"position must have shape \(3,\)"):
        magswarm.Cuboid((0.01, 0.01, 0.01), (0, 0, 1), position=(0, 0))
    with pytest.warns(RuntimeWarning, match="normalised to a unit quaternion"):
        c = magswarm.Cuboid((0.01, 0.01, 0.01), (0, 0, 1), orientation=(0, 0, 0, 2))
    assert np.allclose(c.quaternion, [0, 0, 0, 1])
    with pytest.raises(ValueError, match="no magnets"):
        magswarm.getB(magswarm.Actuator([]), [0, 0, 0.05], backend="cpu")


def test_scene_errors_carry_the_scene_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[[actuator.magnet]]\ndimension = [0.01, 0.0, 0.01]\npolarization = [0, 0, 1]\n")
    with pytest.raises(ValueError, match=r"actuator.magnet\[0\].dimension\[1\]"):
        magswarm.Scene.from_toml(p)
    with pytest.raises(ValueError, match="cannot load the scene"):
        magswarm.Scene.from_toml(tmp_path / "missing.toml")
    only_magnets = magswarm.Scene.from_str(
        "[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0, 0, 1]\n"
    )
    with pytest.raises(ValueError, match=r"has no `\[workspace\]` section"):
        magswarm.swarm(only_magnets, backend="cpu")


def test_bad_map_arguments():
    with pytest.raises(ValueError, match="unknown quantity `curl`; choose from b, jacobian, grad, force"):
        magswarm.field_map(SCENE, quantities=("b", "curl"), resolution=(4, 4), backend="cpu")
    with pytest.raises(ValueError, match="u_range must be two finite numbers"):
        magswarm.field_map(SCENE, u_range=(0.03, -0.03), resolution=(4, 4), backend="cpu")
    with pytest.raises(ValueError, match="robot_radius must be a positive length"):
        magswarm.field_map(SCENE, robot_radius=-1, resolution=(4, 4), backend="cpu")
    with pytest.raises(ValueError, match="must be non-zero and not parallel"):
        magswarm.field_map(SCENE, origin=(0, 0, 0), u_axis=(1, 0, 0), v_axis=(2, 0, 0), backend="cpu")
    with pytest.raises(ValueError, match="duration must be a positive number of seconds"):
        magswarm.swarm(SCENE, duration=-1.0, backend="cpu")


def run_python(code, **env):
    e = dict(os.environ)
    e.update(env)
    e.pop("WGPU_ADAPTER_NAME", None)
    return subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=120)


def test_no_adapter_gpu_is_an_error_and_auto_falls_back_with_a_warning():
    # WGPU_BACKEND=dx12 hides every adapter of a Linux machine (a fresh process: the device
    # is opened once per process). `gpu` is then an error naming what the machine has;
    # `auto` computes on the f64 CPU path and says so.
    if sys.platform == "win32":
        pytest.skip("dx12 exists on Windows")
    code = (
        "import warnings, magswarm\n"
        "try:\n"
        "    magswarm.getB(magswarm.Scene.default(), [0, 0, 0.05], backend='gpu')\n"
        "except magswarm.DeviceError as e:\n"
        "    print('ERROR', e)\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    b = magswarm.getB(magswarm.Scene.default(), [0, 0, 0.05])\n"
        "print('DTYPE', b.dtype)\n"
        "print('WARN', [str(x.message) for x in w])\n"
    )
    r = run_python(code, WGPU_BACKEND="dx12")
    assert r.returncode == 0, r.stderr
    assert "ERROR no GPU adapter on the backends WGPU_BACKEND=`dx12` selects" in r.stdout, r.stdout
    assert "DTYPE float64" in r.stdout
    assert "backend='auto' found no GPU" in r.stdout and "using the f64 CPU path" in r.stdout


def test_a_misspelt_adapter_variable_is_an_error_even_with_auto():
    r = run_python(
        "import magswarm\nmagswarm.getB(magswarm.Scene.default(), [0, 0, 0.05])\n",
        WGPU_POWER_PREF="fastest",
    )
    assert r.returncode != 0
    assert "WGPU_POWER_PREF=`fastest` is not understood; allowed: high, low, none" in r.stderr


def test_device_by_name(device):
    assert device.name in repr(device)
    same = magswarm.Device(adapter=device.name[:4].upper())
    assert same.name == device.name
    with pytest.raises(magswarm.DeviceError, match="matches no adapter; available: "):
        magswarm.Device(adapter="no-such-adapter-anywhere")
    with pytest.raises(ValueError, match="device= was given with backend='cpu'"):
        magswarm.getB(SCENE, [0, 0, 0.05], backend="cpu", device=device)
