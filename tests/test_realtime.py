"""The wall-clock loop (mjcyl.realtime): its timing report, its safe stops, and the simulated device
against the env it runs."""

import json
import math
import time

import numpy as np
import pytest

from mjcyl.cli import main
from mjcyl.control import Controller, Design, Reading
from mjcyl.control.factory import build, resolve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.realtime import Device, Limits, Sample, SimDevice, run_loop


class Spring(Device):
    """In the loop's process: θ̈ = τ / J − k θ, stepped at each read; it logs every command."""

    def __init__(self, omega_at: float | None = None) -> None:
        self.commands: list[float] = []
        self.stopped = 0
        self.omega_at = omega_at  # s: from then on it reads a speed of 100 rad/s

    def start(self) -> float:
        self.theta, self.omega, self.torque, self.begun = 0.0, 0.0, 0.0, time.perf_counter()
        return self.begun

    def read(self) -> Sample:
        self.omega += 0.01 * (self.torque / 2e-5 - 10.0 * self.theta)
        self.theta += 0.01 * self.omega
        now = time.perf_counter()
        late = self.omega_at is not None and now - self.begun > self.omega_at
        return Sample(now, self.theta, 100.0 if late else self.omega)

    def command(self, action) -> None:
        self.torque = float(action)
        self.commands.append(self.torque)

    def stop(self) -> None:
        self.stopped += 1


class Hold(Controller):
    def __init__(self, after: float = math.inf, nap: float = 0.0) -> None:
        self.after, self.nap = after, nap

    def act(self, r: Reading) -> float:
        time.sleep(self.nap)
        return math.nan if r.t >= self.after else -5e-4 * (r.theta - r.theta_ref)


def test_the_loop_keeps_its_period_and_reports_it():
    device = Spring()
    start = time.perf_counter()
    run = run_loop(device, Hold(), theta_ref=0.1, theta0=0.0, duration=0.5)
    assert 0.49 < time.perf_counter() - start < 1.5  # 50 ticks of 10 ms on the wall clock
    timing = run.timing()
    # a busy machine may make it miss a deadline or two (counted: test_too_many_missed_deadlines_...), never 20
    assert run.stopped is None and timing["ticks"] == 50 and 0 <= timing["misses"] < Limits().misses
    assert 0.0 <= timing["jitter_ms"]["p50"] <= timing["jitter_ms"]["p99"] <= timing["jitter_ms"]["max"]
    assert timing["act_ms"]["p50"] < 10.0 and len(run.samples.tau) == 50
    assert device.commands[-1] == 0.0 and device.stopped == 1  # zero torque, then let go
    assert run.samples.tau[0] == pytest.approx(5e-5)  # -5e-4 N m/rad x (0 - 0.1) rad, as commanded


def test_a_command_that_is_no_action_stops_the_actuator():
    device = Spring()
    run = run_loop(device, Hold(after=0.2), theta_ref=0.1, theta0=0.0, duration=1.0)
    assert run.stopped == "at step 20: returned nan" and len(run.samples.tau) == 20
    assert device.commands[-1] == 0.0 and device.stopped == 1
    assert all(math.isfinite(c) for c in device.commands)  # the NaN never reached the actuator


def test_a_state_outside_its_limits_stops_the_actuator():
    device = Spring(omega_at=0.15)
    run = run_loop(device, Hold(), theta_ref=0.1, theta0=0.0, duration=1.0)
    assert run.stopped is not None and "beyond 30 rad/s" in run.stopped
    assert 14 <= len(run.samples.tau) <= 17 and device.commands[-1] == 0.0


def test_too_many_missed_deadlines_stop_the_actuator():
    device = Spring()
    run = run_loop(device, Hold(nap=0.015), theta_ref=0.1, theta0=0.0, duration=1.0, limits=Limits(misses=3))
    assert run.stopped == "at step 3: 4 deadlines missed, more than the 3 allowed"
    assert device.commands[-1] == 0.0 and run.timing()["act_ms"]["p50"] > 14.0


def test_the_simulated_device_is_the_env_on_the_wall_clock():
    kwargs = {"task": "v2h", "backend": "analytic", "action_type": "continuous"}
    env = EllipticCylinderEnv(**kwargs)
    controller = build(resolve("su", progress=False), Design.of(env))
    run = run_loop(SimDevice(kwargs, steps=100), controller, env.theta_ref, env.theta0, duration=1.0)
    truth = run.truth
    assert run.stopped is None and truth is not None and len(truth.tau) >= 98
    # the torques it applied, replayed through the env, give its trajectory to the last bit
    replay = EllipticCylinderEnv(**kwargs)
    replay.reset(seed=0)
    theta = [replay.step(np.array([tau / env.tau_max], dtype=np.float32))[4]["theta"] for tau in truth.tau]
    assert np.array_equal(np.array(theta), truth.theta[1:])
    # each sample the loop read is the device's state then, or a step either side: the device steps on
    # its own clock in its own process, so a tick that comes late reads a step before (the reading came
    # late) or one after (the device stepped first)
    for k, read in enumerate(run.samples.theta[: len(truth.theta)]):
        assert read in truth.theta[max(0, k - 1) : k + 2], k
    assert truth.metrics()["ise"] > 0 and abs(truth.theta[-1] - env.theta_ref) < 0.1


def test_mjcyl_run_reports_timing_and_the_episode_beside_simulation(capsys):
    argv = ["run", "--controller", "su", "--task", "v2h", "--backend", "analytic", "--duration", "1.5", "--json"]
    main(argv)
    report = json.loads(capsys.readouterr().out)
    assert report["timing"]["ticks"] == 150 and set(report["timing"]["jitter_ms"]) == {"p50", "p99", "max"}
    assert report["device"]["steps"] >= 148 and report["simulation"]["steps"] == 150
    assert report["device"]["ise"] == pytest.approx(report["simulation"]["ise"], rel=0.2)


def test_the_docs_bench_device_runs_the_loop_on_a_stand_in_camera_and_coil():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parent.parent / "docs" / "examples" / "bench_device.py"
    spec = importlib.util.spec_from_file_location("bench_device", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    currents: list[float] = []
    frames = iter(range(10_000))

    def camera():
        return time.perf_counter(), 0.001 * next(frames)  # turning at 0.1 rad/s

    device = module.BenchDevice(camera, currents.append, newton_metres_per_ampere=2e-3)
    run = run_loop(device, Hold(), theta_ref=0.0, theta0=0.0, duration=0.2)
    assert run.stopped is None and len(run.samples.tau) == 20
    assert currents[0] == 0.0 and currents[-1] == 0.0  # off at the start and at the end
    assert currents[5] == pytest.approx(run.samples.tau[4] / 2e-3)  # the torque as a current
