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


def test_the_wheel_says_what_an_adopter_looks_for(wheel):
    """The licence its metadata names, type hints marked as shipped (PEP 561), `python -m mjcyl`."""
    archive = zipfile.ZipFile(wheel)
    names = archive.namelist()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "mjcyl/py.typed" in names and "analytic/py.typed" in names and "mjcyl/__main__.py" in names
    (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
    text = archive.read(metadata).decode()
    assert "License-File: LICENSE" in text and "Classifier: Typing :: Typed" in text and "Author:" in text


def test_python_m_mjcyl_is_the_command():
    out = subprocess.run([sys.executable, "-m", "mjcyl", "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "usage: mjcyl" in out.stdout


SUBPROCESS = """
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

if __name__ == "__main__":  # spawn and forkserver import this file again in each worker
    envs = make_vec_env(
        "mjcyl:mjcyl/EllipticCylinder-v0",  # Gymnasium imports the module before it looks the id up
        n_envs=1,
        vec_env_cls=SubprocVecEnv,
        vec_env_kwargs={"start_method": "%s"},
        env_kwargs={"task": "v2h", "backend": "analytic"},
    )
    print(envs.reset().shape, envs.step([2])[1][0])
    envs.close()
"""


@pytest.mark.parametrize("method", ["spawn", "forkserver"])
@pytest.mark.slow
def test_fresh_worker_processes_find_the_env(method, tmp_path):
    """SB3's SubprocVecEnv workers never import mjcyl themselves: the module-prefixed id has Gymnasium
    import it (Gymnasium 1.x dropped the entry-point plugins that would register it on its import)."""
    script = tmp_path / "workers.py"
    script.write_text(SUBPROCESS % method)
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    shape, reward = out.stdout.split(")")
    assert shape == "(1, 3" and float(reward) < 0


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
