"""Extreme but finite inputs (issue 27, sections 4a and 5): plant values, starts, latencies and render
settings outside their physical ranges are one-line ValueErrors naming the value; just inside them
the plant runs on both backends; and a render that fails midway leaves the file that was there."""

from __future__ import annotations

import math
import os
import time

import imageio.v2 as imageio
import numpy as np
import pytest
from test_render import FullTorque

import mjcyl  # noqa: F401  (chooses the GL backend)
from analytic import EllipticCylinder, Plant
from analytic import plant as plant_module
from mjcyl.env import EllipticCylinderEnv
from mjcyl.evaluate import evaluate
from mjcyl.model import load_model
from mjcyl.render import Renderer, render_video, write_video
from mjcyl.rollout import rollout
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT
from mjcyl.wrappers import Latency

J0 = Plant().cylinder.inertia(0.0)  # the paper's cylinder's lightest inertia, I + m b² [kg m²]


def one_line_error(name: str, make) -> str:
    """The ValueError `make()` raises: one line, naming `name` first."""
    with pytest.raises(ValueError) as caught:
        make()
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{name} "), message
    return message


def test_the_plant_knows_the_steps_it_is_simulated_at():
    assert plant_module.CONTROL_PERIOD == CONTROL_DT
    assert plant_module.PHYSICS_STEP == pytest.approx(CONTROL_DT / ANALYTIC_SUBSTEPS)
    assert load_model().opt.timestep <= plant_module.PHYSICS_STEP  # MuJoCo's is finer


# The issue's cases, as `mjcyl evaluate --controller su --task h2v ...` passes them on.
@pytest.mark.parametrize(
    ("values", "name"),
    [
        ({"mass": 1e308}, "mass"),  # was "math domain error"
        ({"mass": 1e300}, "mass"),  # played and never moved
        ({"tau_max": 1e300}, "tau_max"),  # was "Box low is out of bounds"
        ({"a": 1e10}, "a"),  # was "Matrix is not positive definite"
        ({"b": 1e-300}, "b"),  # was a ZeroDivisionError
        ({"latency": 100_000_000}, "latency"),  # was a MemoryError
    ],
)
def test_the_issues_extreme_values_are_one_line_errors(values, name):
    message = one_line_error(name, lambda: evaluate("su", task="h2v", backend="analytic", progress=False, **values))
    assert f"got {next(iter(values.values()))!r}" in message


EDGES = [  # name, values just inside, the same just outside; the rest the paper's
    ("mass", {"mass": 1e-6, "tau_max": 1e-9}, {"mass": 0.99e-6, "tau_max": 1e-9}),
    ("mass", {"mass": 10.0}, {"mass": 10.01}),
    ("a", {"a": 1.0, "b": 0.1}, {"a": 1.001, "b": 0.1}),
    ("b", {"mass": 1e-6, "a": 1.3e-4, "b": 1e-4, "tau_max": 1e-12}, {"mass": 1e-6, "a": 1.3e-4, "b": 0.99e-4}),
    ("a/b", {"a": 0.26}, {"a": 0.2601}),
    ("g", {"g": 100.0}, {"g": 100.1}),
    ("tau_max", {"tau_max": 1e-12}, {"tau_max": 0.99e-12}),
    # full torque turns the cylinder at most 0.5 rad from rest in a 10 ms step: τ_max ≤ 1e4 rad/s² J(0)
    ("tau_max", {"tau_max": 0.999e4 * J0}, {"tau_max": 1.001e4 * J0}),
    (
        "tau_max",
        {"mass": 10.0, "a": 1.0, "b": 1.0, "tau_max": 10.0},
        {"mass": 10.0, "a": 1.0, "b": 1.0, "tau_max": 10.1},
    ),
    ("viscous", {"viscous": 0.999 * 250 * J0}, {"viscous": 1.001 * 250 * J0}),  # c/J ≤ 250/s
    ("rolling_resistance", {"rolling_resistance": 0.999 * 0.3 * 0.026}, {"rolling_resistance": 1.001 * 0.3 * 0.026}),
    ("friction", {"friction": 1e-3}, {"friction": 0.99e-3}),
    ("friction", {"friction": 2.0}, {"friction": 2.01}),
    ("actuator_lag", {"actuator_lag": 1.0}, {"actuator_lag": 1.01}),
    ("tau_rate_max", {"tau_rate_max": 2e-3}, {"tau_rate_max": 1.9e-3}),  # a full swing of ±τ_max within 1 s
    ("magnet_angle", {"actuation": "field", "magnet_angle": 2 * math.pi}, {"actuation": "field", "magnet_angle": 6.3}),
    # the rocking about the minor axis, 250 rad/s at most: a 10:1 ellipse needs b ≥ 0.59 mm
    ("a, b and g", {"a": 6e-3, "b": 6e-4}, {"a": 5.85e-3, "b": 5.85e-4}),
]


@pytest.mark.parametrize(("name", "inside", "outside"), EDGES, ids=[f"{e[0]}-{i}" for i, e in enumerate(EDGES)])
def test_just_inside_is_a_plant_and_just_outside_names_the_value(name, inside, outside):
    Plant(**inside)
    one_line_error(name, lambda: Plant(**outside))


def test_the_reasons_are_in_the_message():
    message = one_line_error("tau_max", lambda: Plant(tau_max=10.0))
    assert "from 1e-12 to 0.2268 N m" in message and "0.5 rad from rest in one 10 ms control step" in message
    assert "at most 10" in one_line_error("a/b", lambda: EllipticCylinder(0.02, 0.3, 0.026))
    assert "0 or at least 0.002" in one_line_error("tau_rate_max", lambda: Plant(tau_rate_max=1e-300))


CORNERS = [  # the extremes of the ranges together: each must still run
    {"mass": 1e-6, "a": 1.3e-4, "b": 1e-4, "tau_max": 1e-12},  # the smallest and lightest
    {"mass": 1e-6, "a": 1.3e-4, "b": 1e-4, "tau_max": 1.6e-10},  # ... at its strongest torque
    {"mass": 10.0, "a": 1.0, "b": 0.1, "tau_max": 10.0},  # the largest and heaviest, flattest
    {"mass": 1e-6, "a": 1.0, "b": 0.1, "tau_max": 2.6e-3},  # large and light
    {"friction": 2.0, "viscous": 0.999 * 250 * J0, "g": 100.0},
    {"friction": 1e-3, "rolling_resistance": 0.999 * 0.3 * 0.026},
    {"actuation": "field", "magnet_angle": -2 * math.pi, "actuator_lag": 1.0},
    {"tau_rate_max": 2e-3},
]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("values", CORNERS)
def test_the_corners_of_the_ranges_run_on_both_backends(backend, values):
    env = EllipticCylinderEnv(task="h2v", backend=backend, **values)
    env.reset()
    for _ in range(5):  # full torque: at most 500 rad/s by then (1e4 rad/s² at most), short of divergence
        _, _, terminated, truncated, info = env.step(2)
        assert not info["diverged"]
        if terminated or truncated:  # slipped or flew: the episode's end, said in info
            break


def test_starts_and_targets_have_a_physical_range():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    for options in ({"theta0": 32 * math.pi}, {"theta0": -32 * math.pi, "omega0": 1000.0}, {"omega0": -1000.0}):
        env.reset(options=options)
    for options, name in (
        ({"theta0": 1e300}, "theta0"),  # was an inf observation, not flagged as diverged
        ({"theta0": 32 * math.pi + 0.01}, "theta0"),
        ({"theta0": float("nan")}, "theta0"),
        ({"omega0": 1e300}, "omega0"),
        ({"omega0": -1000.1}, "omega0"),  # one the env would call diverged
        ({"omega0": "fast"}, "omega0"),
    ):
        assert "got" in one_line_error(name, lambda o=options: env.reset(options=o))
    one_line_error("theta_ref", lambda: EllipticCylinderEnv(backend="analytic", theta_ref=1e300))


def test_an_observation_that_overflows_float32_is_diverged():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    env.reset()
    env.backend.theta = 1e39  # finite in float64, not in float32: only a broken step gets there from a valid start
    with np.errstate(over="ignore"):
        observation, _, terminated, truncated, info = env.step(1)
    assert truncated and info["diverged"] and not terminated
    assert np.isfinite(observation).all()  # the last good observation


def test_a_state_mujoco_resets_is_diverged(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    env = EllipticCylinderEnv(task="h2v", backend="mujoco")
    env.reset()
    physics = env.backend.physics
    physics.data.qpos[physics._roll] = 1e39
    assert env.step(1)[4]["diverged"]


def test_latency_has_a_physical_range():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    late = Latency(env, 100)
    late.reset()
    assert late.step(1)[4]["measured"] == (0.0, 0.0)  # still the first reading
    for steps in (101, -1, True, 2.0):
        one_line_error("latency", lambda s=steps: Latency(env, s))


def test_render_settings_have_a_range(tmp_path):
    env = EllipticCylinderEnv(task="h2v", backend="analytic", episode_steps=3)
    traj = rollout(env, FullTorque())
    for kwargs, name in (
        ({"fps": 1e6}, "fps"),  # frame_times would list 1e6 frames a second of video
        ({"fps": 0.5}, "fps"),
        ({"slow_motion": 1e-300}, "slow_motion"),  # would list 1e300 frames
    ):
        render = lambda k=kwargs: render_video(traj, env.cylinder, 1e-3, tmp_path / "v.mp4", progress=False, **k)  # noqa: E731
        one_line_error(name, render)
    one_line_error("width and height", lambda: Renderer(env.cylinder, 1e-3, 0.0, 100_000, 480))
    assert not list(tmp_path.iterdir())  # refused before anything was written


# -- a render that fails midway ---------------------------------------------------------------------
def frames(n: int, shade: int) -> list[np.ndarray]:
    return [np.full((32, 48, 3), (shade + 10 * k) % 256, dtype=np.uint8) for k in range(n)]


def count_frames(path) -> int:
    with imageio.get_reader(path, format="FFMPEG") as reader:
        return sum(1 for _ in reader.iter_data())


@pytest.fixture
def good_video(tmp_path):
    """A good earlier video at the path, and its bytes."""
    path = tmp_path / "rollout.mp4"
    assert write_video(path, frames(6, 50), fps=10) == 6
    return path, path.read_bytes()


def test_a_render_whose_frames_fail_midway_leaves_the_earlier_video(good_video):
    path, before = good_video

    def broken():
        yield from frames(4, 120)
        # while it renders, the video goes to a hidden file beside, with its suffix; the old one stands
        for _ in range(100):  # ffmpeg opens it once it has the first frame
            temp = [name for name in os.listdir(path.parent) if name != path.name]
            if temp:
                break
            time.sleep(0.05)
        assert len(temp) == 1 and temp[0].startswith(".rollout.") and temp[0].endswith(".mp4"), temp
        assert path.read_bytes() == before
        raise RuntimeError("the renderer died")

    with pytest.raises(RuntimeError, match="the renderer died"):
        write_video(path, broken(), fps=10)
    assert path.read_bytes() == before and count_frames(path) == 6
    assert [p.name for p in path.parent.iterdir()] == ["rollout.mp4"]  # no temporary file behind


def test_a_render_whose_encoder_fails_midway_leaves_the_earlier_video(good_video, monkeypatch):
    import imageio_ffmpeg

    path, before = good_video
    real = imageio_ffmpeg.write_frames

    def full_disk(*args, **kwargs):  # ffmpeg's pipe breaks after three frames, as on a full disk
        writer = real(*args, **kwargs)
        sent = 0
        frame = yield
        writer.send(None)
        try:
            while True:
                frame = yield
                sent += 1
                if sent > 3:
                    raise OSError(28, "No space left on device")
                writer.send(frame)
        finally:
            writer.close()

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", full_disk)
    with pytest.raises(RuntimeError, match=r"writing '.*rollout\.mp4' failed: .*No space left"):
        write_video(path, frames(8, 200), fps=10)
    assert path.read_bytes() == before and count_frames(path) == 6
    assert [p.name for p in path.parent.iterdir()] == ["rollout.mp4"]


def test_a_finished_render_replaces_the_earlier_video(good_video):
    path, before = good_video
    assert write_video(path, frames(9, 30), fps=10) == 9
    assert path.read_bytes() != before and count_frames(path) == 9
    assert [p.name for p in path.parent.iterdir()] == ["rollout.mp4"]
