"""The wheel ships both packages and the model; the installed package finds it outside the repo."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    pytest.importorskip("hatchling")
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(ROOT)],
        check=True,
    )
    (path,) = out.glob("mjcyl-*.whl")
    return path


def test_wheel_contents(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "mjcyl/models/ellipse.xml" in names
    assert "analytic/cylinder.py" in names and "mjcyl/env.py" in names
    assert any(n.endswith("entry_points.txt") for n in names)


def test_installed_wheel_loads_its_own_model(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = (
        "import mjcyl, gymnasium as gym; p = mjcyl.model_path(); print(p); "
        "env = gym.make(mjcyl.ENV_ID, backend='mujoco'); env.reset(); env.step(2)"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    cmd = [sys.executable, "-c", code]
    out = subprocess.run(cmd, cwd=tmp_path, env=env, check=True, capture_output=True, text=True)
    assert Path(out.stdout.strip()) == site / "mjcyl" / "models" / "ellipse.xml"


def test_analytic_needs_neither_mujoco_nor_gymnasium():
    code = (
        "import sys; sys.modules['mujoco'] = None; sys.modules['gymnasium'] = None; "
        "import analytic; print(analytic.EllipticCylinder(0.02, 0.034, 0.026).center_height(0.0))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, capture_output=True, text=True)
    assert float(out.stdout) == 0.026
