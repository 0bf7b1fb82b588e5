"""Offscreen rendering: frames, the env's rgb_array mode on both backends, MP4 videos, a missing GL,
`mjcyl render`, and the plots."""

from __future__ import annotations

import ctypes
import importlib.util
import os
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

import mjcyl  # noqa: F401  (chooses the GL backend)
from analytic import EllipticCylinder
from mjcyl import gl, plots
from mjcyl.control import SwingUpLQR
from mjcyl.control.base import Controller, Reading
from mjcyl.env import EllipticCylinderEnv
from mjcyl.render import Renderer, render_video
from mjcyl.rollout import rollout

CYLINDER = EllipticCylinder(0.020, 0.034, 0.026)
W, H = 160, 120  # small frames: the tests check content, not looks


def decode(path) -> list[np.ndarray]:
    with imageio.get_reader(path, format="FFMPEG") as reader:
        return [frame for frame in reader.iter_data()]


@pytest.fixture(scope="module")
def renderer():
    with Renderer(CYLINDER, 1e-3, np.pi / 2, W, H) as r:
        yield r


def test_frame_shape_and_it_follows_the_state(renderer):
    rest = renderer.frame(0.0, 0.0, CYLINDER.b, 0.0, 0.0)
    assert rest.shape == (H, W, 3) and rest.dtype == np.uint8
    assert rest.std() > 10  # a picture, not a blank
    assert np.array_equal(rest, renderer.frame(0.0, 0.0, CYLINDER.b, 0.0, 0.0))  # same state, same picture
    turned = renderer.frame(1.0, float(CYLINDER.rolled_distance(1.0, 0.0)), float(CYLINDER.center_height(1.0)), 0, 0)
    assert np.abs(turned.astype(int) - rest).mean() > 2
    pushed = renderer.frame(0.0, 0.0, CYLINDER.b, 0.0, 1e-3)  # the torque bar fills
    assert 0 < np.abs(pushed.astype(int) - rest).mean() < 2


def test_the_target_marker_moves_with_theta_ref(renderer):
    other = Renderer(CYLINDER, 1e-3, np.pi, W, H)
    try:
        a, b = renderer.frame(0.0, 0.0, CYLINDER.b, 0.0, 0.0), other.frame(0.0, 0.0, CYLINDER.b, 0.0, 0.0)
    finally:
        other.close()
    assert np.abs(a.astype(int) - b).sum(axis=2).astype(bool).sum() > 20  # pixels of the marker


def test_both_backends_draw_alike_and_frames_change():
    frames = {}
    for backend in ("analytic", "mujoco"):
        env = EllipticCylinderEnv(task="h2v", backend=backend, render_mode="rgb_array", width=W, height=H)
        env.reset(seed=0)
        first = env.render()
        for _ in range(40):  # 0.4 s of full torque: the backends agree to well under a mrad
            env.step(2)
        frames[backend] = (first, env.render())
        env.close()
    for first, later in frames.values():
        assert first.shape == (H, W, 3)
        assert np.abs(later.astype(int) - first).mean() > 2
    for k in range(2):
        diff = np.abs(frames["analytic"][k].astype(int) - frames["mujoco"][k])
        assert diff.mean() < 0.5, diff.mean()


def test_render_without_a_render_mode_warns_and_returns_none():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_video_decodes_with_the_expected_frames(tmp_path):
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous", episode_steps=150)
    traj = rollout(env, SwingUpLQR(env.plant, env.theta_ref))
    info = render_video(
        traj, env.cylinder, env.tau_max, tmp_path / "v.mp4", fps=20, seconds=1.25, width=W, height=H, progress=False
    )
    frames = decode(tmp_path / "v.mp4")
    assert info["frames"] == len(frames) == 25  # 1.25 s at 20 fps, real time
    assert frames[0].shape == (H, W, 3)
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 2
    with imageio.get_reader(tmp_path / "v.mp4", format="FFMPEG") as reader:
        meta = reader.get_meta_data()
    assert meta["codec"] == "h264" and meta["fps"] == 20


def test_slow_motion_replays_the_manoeuvre_marked_as_such(tmp_path):
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous", episode_steps=150)
    traj = rollout(env, SwingUpLQR(env.plant, env.theta_ref))
    fps, seconds, slow = 20, 1.0, 0.5
    w, h = 320, 240  # the label needs room
    info = render_video(
        traj, env.cylinder, env.tau_max, tmp_path / "s.mp4", fps, seconds, w, h, progress=False, slow_motion=slow
    )
    span = traj.replay_span()
    assert traj.metrics()["settling_time"] + 0.25 == pytest.approx(span)
    replay = round(span * fps / slow) + 1  # the manoeuvre from t = 0 to its end, at half speed
    frames = decode(tmp_path / "s.mp4")
    assert info["frames"] == len(frames) == round(seconds * fps) + replay
    # The replay starts from the first picture again, with the label top right (the HUD's other
    # side, top left, shows the same time 0.00 s): they differ only in the label's corner.
    first, again = frames[0].astype(int), frames[round(seconds * fps)].astype(int)
    diff = np.abs(first - again).sum(axis=2) > 60
    assert diff[: h // 6, w // 2 :].sum() > 100 and diff[h // 4 :, :].mean() < 0.002
    with pytest.raises(ValueError, match="between 0 and 1"):
        render_video(traj, env.cylinder, env.tau_max, tmp_path / "t.mp4", slow_motion=2.0)


class FullTorque(Controller):
    action_type = "discrete"

    def act(self, reading: Reading) -> int:
        return 2


def test_frames_between_control_steps_are_interpolated():
    from mjcyl.render import frame_times, state_at

    traj = rollout(EllipticCylinderEnv(task="h2v", backend="analytic", episode_steps=20), FullTorque())
    times = [t for t, _ in frame_times(traj, fps=250, seconds=0.05)]  # 4 ms apart: between the 10 ms steps
    assert np.allclose(np.diff(times), 0.004) and len(times) == 12
    states = np.array([state_at(traj, t) for t in times])
    for column, values in ((0, traj.theta), (1, traj.x), (2, traj.z)):
        assert np.allclose(states[:, column], np.interp(times, traj.t, values))
    assert np.all(states[:, 4] == 1e-3)  # the torque held over each step


def test_bad_sizes_are_clear_errors():
    with pytest.raises(ValueError, match="even"):
        Renderer(CYLINDER, 1e-3, 0.0, 161, 120)
    with pytest.raises(ValueError, match="render_mode"):
        EllipticCylinderEnv(render_mode="human")


def _osmesa_present() -> bool:
    for library in ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
        try:
            ctypes.CDLL(library)
            return True
        except OSError:
            pass
    return False


@pytest.mark.skipif(_osmesa_present(), reason="OSMesa is installed here")
def test_a_missing_gl_library_is_a_one_line_error_not_a_crash():
    code = "import mjcyl\nfrom mjcyl.cli import main\nraise SystemExit(main(['render', '--controller', 'su']))"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "MUJOCO_GL": "osmesa"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "libOSMesa" in lines[0] and "apt install" in lines[0], out.stderr


def test_a_broken_gl_is_found_by_the_probe_and_a_slow_one_times_out(monkeypatch):
    monkeypatch.setattr(gl, "_checked", None)
    monkeypatch.setenv("MUJOCO_EGL_DEVICE_ID", "99")  # a device that does not exist
    if os.environ.get("MUJOCO_GL") == "egl":
        with pytest.raises(gl.RenderError, match=r"not available.*install"):
            gl.check()
    monkeypatch.delenv("MUJOCO_EGL_DEVICE_ID")
    with pytest.raises(gl.RenderError, match="did not start within"):
        gl.check(timeout=1e-3)
    assert gl.check() == os.environ.get("MUJOCO_GL")


RENDER_THEN_TRAIN = """
import importlib.util, sys
import gymnasium as gym
import mjcyl
from stable_baselines3 import DQN
env = gym.make(mjcyl.ENV_ID, task="h2v", backend="analytic", render_mode="rgb_array", width=64, height=48)
env.reset(seed=0)
picture = env.render()  # the first GL context: Mesa's driver and, in software, its LLVM come in here
model = DQN("MlpPolicy", env, learning_starts=64, batch_size=32, seed=0, device="cpu")
model.learn(300)
if importlib.util.find_spec("triton") is not None:  # the default (CUDA) torch build brings it
    import triton  # noqa: F401  (torch imports it lazily; import it for certain)
loaded = "triton._C.libtriton" in sys.modules  # the library with its own LLVM (not a stub torch may set)
print("triton" if loaded else "no-triton", float(picture.std()), float(env.render().std()))
"""


@pytest.mark.slow
def test_render_then_build_and_train_a_dqn_in_one_process():
    """Issue 13: with the default torch build, its triton used to crash a process that had rendered
    (two LLVMs, mjcyl.gl's docstring says why). In a child process, so a crash fails this test
    alone; on a CPU build of torch there is no triton and it shows that training after a render works."""
    out = subprocess.run([sys.executable, "-c", RENDER_THEN_TRAIN], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    name, first, later = out.stdout.split()[-3:]
    assert float(first) > 10 and float(later) > 10  # pictures, before and after training
    assert (name == "triton") == (importlib.util.find_spec("triton") is not None)


@pytest.mark.skipif(importlib.util.find_spec("triton") is None, reason="no triton here (a CPU build of torch)")
def test_gl_started_before_mjcyl_is_a_warning_not_a_crash():
    code = (
        "import mujoco\n"
        "context = mujoco.GLContext(64, 64)\n"
        "context.make_current()\n"
        "mujoco.MjrContext(mujoco.MjModel.from_xml_string('<mujoco/>'), mujoco.mjtFontScale.mjFONTSCALE_100)\n"
        "import mjcyl\n"
        "print('imported')\n"
    )
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL") or "egl"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0 and "imported" in out.stdout, out.stderr
    assert "RuntimeWarning" in out.stderr and "Import mjcyl before anything renders" in out.stderr


@pytest.mark.slow
def test_render_cli_writes_an_mp4(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjcyl.cli",
            "render",
            "--task",
            "v2v",
            "--backend",
            "analytic",
            "--controller",
            "su",
            "--seconds",
            "0.5",
            "--width",
            "320",
            "--height",
            "240",
            "--out",
            str(tmp_path / "new" / "r.mp4"),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stderr
    assert "15 frames at 30 fps, 320 x 240" in out.stdout and "ise" in out.stdout
    assert f"created the folder {tmp_path / 'new'}" in out.stderr  # missing folders are made, and said
    frames = decode(tmp_path / "new" / "r.mp4")
    assert len(frames) == 15 and frames[0].shape == (240, 320, 3)


@pytest.mark.slow
def test_plots_are_written(tmp_path):
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", episode_steps=200)
    traj = rollout(env, SwingUpLQR(env.plant, env.theta_ref))
    heat = plots.reward_heatmaps(tmp_path / "rewards.png")
    grid = plots.theta_grid([("a", traj), ("b", traj), ("c", traj)], tmp_path / "grid.png", columns=2)
    for path in (heat, grid):
        image = imageio.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.std() > 10


@pytest.mark.parametrize(
    "user, present, chosen, unavailable",
    [
        (None, {"egl", "osmesa"}, "egl", False),
        (None, {"osmesa"}, "osmesa", False),  # the fallback
        (None, set(), "disable", True),  # import mujoco must still work; check() says what to install
        ("osmesa", {"egl"}, "disable", True),  # the user's choice wins, or fails clearly
        ("egl", {"egl"}, "egl", False),
        ("glfw", set(), "glfw", False),  # not ours to judge
    ],
)
def test_the_gl_backend_is_chosen_before_mujoco_loads(monkeypatch, user, present, chosen, unavailable):
    monkeypatch.delitem(sys.modules, "mujoco")  # as before `import mujoco`; monkeypatch puts it back
    monkeypatch.setattr(gl, "_unavailable", None)
    monkeypatch.setattr(gl, "platform", type("P", (), {"system": staticmethod(lambda: "Linux")}))
    libraries = {library: name for name, libs in gl.CANDIDATES for library in libs}
    monkeypatch.setattr(gl, "_loadable", lambda library: libraries[library] in present)
    if user is None:
        monkeypatch.delenv("MUJOCO_GL", raising=False)
    else:
        monkeypatch.setenv("MUJOCO_GL", user)
    gl.choose()
    assert os.environ["MUJOCO_GL"] == chosen
    assert (gl._unavailable is not None) == unavailable
    if unavailable:
        monkeypatch.setattr(gl, "_checked", None)
        with pytest.raises(gl.RenderError, match="apt install"):
            gl.check()
