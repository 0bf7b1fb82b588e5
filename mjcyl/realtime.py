"""A controller on the wall clock against a device: a bench's sensor and actuator, or a simulated one.

A `Device` is what a lab writes for its bench (a camera tracker and a coil driver): `start()`,
`read()` the latest sample (its timestamp, θ, and θ̇ or None), `command()` a torque [N m] (or one of
the three discrete actions) and `stop()` (zero torque). `run_loop` calls the controller once per
period on absolute deadlines (time.perf_counter, the monotonic clock every process shares), records
each tick's lateness (jitter) and each deadline it missed (the command went out after the next
tick was due), and stops safely, zero torque first, on:

- a state outside `Limits` (not finite, |θ − θ_ref| or |θ̇| beyond them);
- a command that is no action (raised, NaN, out of range: mjcyl.control.guard's checks);
- more missed deadlines than `Limits.misses`.

`SimDevice` is either backend in real time in a process of its own, with the bench's sensor noise,
latency and actuator lag (the env's and wrappers' terms): every period, on its own clock, it applies
the latest command for the next period and publishes what its sensor reads. The loop ticks PHASE
after it, so a command in time is the next period's; a late one leaves the old command on for
another period, as a real actuator would.
"""

from __future__ import annotations

import abc
import math
import multiprocessing
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mjcyl.control.base import Controller, Reading
from mjcyl.control.guard import ControllerFailure, checked_action
from mjcyl.timing import CONTROL_DT
from mjcyl.trajectory import Trajectory

PHASE = 0.002  # s: the loop's ticks after the device's, time for its sample to be published
SPIN = 0.001  # s: the last part of a wait is spun, not slept (sleep overshoots by ~0.1 ms)


@dataclass(frozen=True)
class Sample:
    """A device's reading: its time [s, perf_counter's clock], θ [rad] and θ̇ [rad/s] (None: angle alone)."""

    t: float
    theta: float
    omega: float | None


class Device(abc.ABC):
    """A bench's sensor and actuator. `action_type` says what command() takes: "continuous", a torque
    [N m]; "discrete", 0/1/2 (−τ_max, 0, +τ_max). `tau_max` [N m] is the actuator's limit."""

    action_type: str = "continuous"
    tau_max: float = 1e-3

    @abc.abstractmethod
    def start(self) -> float:
        """Make ready, actuator off; return the time [s, perf_counter] of the first sample."""

    @abc.abstractmethod
    def read(self) -> Sample:
        """The latest sample."""

    @abc.abstractmethod
    def command(self, action: float | int) -> None:
        """Apply this command until the next one."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Zero torque and let go (safe to call more than once)."""

    def off(self) -> float | int:
        """The command that is no torque."""
        return 1 if self.action_type == "discrete" else 0.0


@dataclass(frozen=True)
class Limits:
    """When the loop stops the actuator: |θ − θ_ref| [rad] or |θ̇| [rad/s] beyond these, or more
    than `misses` deadlines missed."""

    angle: float = 4 * math.pi
    omega: float = 30.0  # rad/s: past ~26 rad/s the cylinder hops off the plane
    misses: int = 20


@dataclass
class LoopRun:
    """What a run on the wall clock did: the samples the controller read and the commands it gave
    (a Trajectory, tau in N m), each tick's lateness [s] and its sample's age, the deadlines missed, and why it stopped
    early (None: it ran its whole time). `truth` is the device's own record, where it keeps one."""

    samples: Trajectory
    lateness: np.ndarray
    ages: np.ndarray  # s: how old each sample was when read (the tick's time less the sample's)
    misses: int
    stopped: str | None
    truth: Trajectory | None = None
    act_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def timing(self) -> dict:
        """The period's jitter (tick lateness) and the controller's time, p50 / p99 / max [ms]."""

        def spread(values: np.ndarray) -> dict:
            if not values.size:
                return {"p50": None, "p99": None, "max": None}
            p50, p99, most = np.percentile(values, [50, 99, 100])
            return {"p50": float(1e3 * p50), "p99": float(1e3 * p99), "max": float(1e3 * most)}

        return {
            "jitter_ms": spread(self.lateness),
            "sample_age_ms": spread(self.ages),
            "act_ms": spread(self.act_seconds),
            "misses": self.misses,
            "ticks": int(self.lateness.size),
        }


def run_loop(
    device: Device,
    controller: Controller,
    theta_ref: float,
    theta0: float,
    duration: float,
    period: float = CONTROL_DT,
    limits: Limits = Limits(),
) -> LoopRun:
    """Play `controller` against `device` for `duration` seconds, one call per `period` (module doc)."""
    if controller.action_type != device.action_type:
        raise ValueError(f"controller gives {controller.action_type} actions but the device takes {device.action_type}")
    steps = round(duration / period)
    theta, omega, tau, lateness, ages, spent = [], [], [], [], [], []
    misses, stopped = 0, None
    torque_device = device.action_type == "continuous"
    try:
        first = device.start()
        controller.reset()
        for k in range(steps):
            deadline = first + k * period + PHASE
            _wait_until(deadline)
            tick = time.perf_counter()
            lateness.append(tick - deadline)
            sample = device.read()
            ages.append(tick - sample.t)
            theta.append(sample.theta)
            omega.append(math.nan if sample.omega is None else sample.omega)
            stopped = _outside(sample, theta_ref, limits)
            if stopped:
                break
            start = time.perf_counter()
            try:
                chosen = controller.act(Reading(sample.theta, sample.omega, k * period, theta_ref))
                action = checked_action(chosen, device.action_type, device.tau_max, torque_device)
            except ControllerFailure as failure:
                stopped = f"at step {k}: {failure}"
                break
            except Exception as error:  # the controller's own
                stopped = f"at step {k}: the controller raised {type(error).__name__}: {error}"
                break
            device.command(action)
            done = time.perf_counter()
            spent.append(done - start)
            tau.append(float(action) if torque_device else (int(action) - 1) * device.tau_max)
            if done > deadline + period - PHASE:  # after the device's next tick: that period kept the old command
                misses += 1
                if misses > limits.misses:
                    stopped = f"at step {k}: {misses} deadlines missed, more than the {limits.misses} allowed"
                    break
        if stopped is None:  # the state the last command led to
            _wait_until(first + steps * period + PHASE)
            sample = device.read()
            theta.append(sample.theta)
            omega.append(math.nan if sample.omega is None else sample.omega)
    finally:
        device.command(device.off())
        device.stop()
    n = min(len(theta), len(tau) + 1)  # a stop after a command and before the next read: that command's state unread
    samples = Trajectory(
        t=period * np.arange(n),
        theta=np.array(theta[:n]),
        omega=np.array(omega[:n]),
        tau=np.array(tau[: n - 1]),
        x=np.zeros(n),
        z=np.zeros(n),
        theta_ref=theta_ref,
        theta0=theta0,
        tau_max=device.tau_max,
        episode_steps=steps,
        failed=stopped,
        act_seconds=np.array(spent),
    )
    truth = getattr(device, "truth", None)
    return LoopRun(samples, np.array(lateness), np.array(ages), misses, stopped, truth, np.array(spent))


def _wait_until(deadline: float) -> None:
    remaining = deadline - time.perf_counter()
    if remaining > SPIN:
        time.sleep(remaining - SPIN)
    while time.perf_counter() < deadline:
        pass


def _outside(sample: Sample, theta_ref: float, limits: Limits) -> str | None:
    values = [sample.theta] + ([] if sample.omega is None else [sample.omega])
    if not all(math.isfinite(v) for v in values):
        return f"the state read is not finite ({sample.theta}, {sample.omega})"
    if abs(sample.theta - theta_ref) > limits.angle:
        return f"theta {sample.theta:.3f} rad is more than {limits.angle:.3g} rad from the target"
    if sample.omega is not None and abs(sample.omega) > limits.omega:
        return f"omega {sample.omega:.2f} rad/s is beyond {limits.omega:g} rad/s"
    return None


# -- the simulated device ---------------------------------------------------------------------------------
class SimDevice(Device):
    """An EllipticCylinderEnv (`env_kwargs`: task, backend, plant or its values, action_type) in real
    time in its own process, read through the sensor (`sensor_noise` (σθ, σω), `latency` steps,
    `angle_only`), seeded by `seed`; `truth` is its true trajectory once stopped."""

    def __init__(
        self,
        env_kwargs: dict[str, Any],
        sensor_noise: tuple[float, float] | None = None,
        latency: int = 0,
        angle_only: bool = False,
        seed: int = 0,
        period: float = CONTROL_DT,
        steps: int = 2048,
    ) -> None:
        from mjcyl.env import EllipticCylinderEnv

        probe = EllipticCylinderEnv(**env_kwargs)  # checked here, in the caller's process
        self.action_type, self.tau_max, self.action_scale = probe.action_type, probe.tau_max, probe.action_scale
        self.spec = (env_kwargs, sensor_noise, latency, angle_only, seed, period, steps)
        self.truth: Trajectory | None = None
        self._process: Any = None

    def start(self) -> float:
        context = multiprocessing.get_context("spawn")
        self._state = context.Array("d", 5)  # samples published, t, theta, omega (nan: none), k
        self._command = context.Value("d", float(self.off()))
        self._stop = context.Event()
        self._results, child = context.Pipe(duplex=False)
        self._process = context.Process(
            target=_simulate, args=(self.spec, self._state, self._command, self._stop, child), daemon=True
        )
        self._process.start()
        waited = time.perf_counter()
        while not self._results.poll(0.1):  # its imports take a few seconds
            if not self._process.is_alive() or time.perf_counter() - waited > 120.0:
                self.stop()
                raise RuntimeError("the simulated device did not start (its process ended or took over 120 s)")
        first = self._results.recv()
        if isinstance(first, str):
            raise RuntimeError(f"the simulated device failed: {first}")
        return float(first)

    def read(self) -> Sample:
        with self._state.get_lock():  # the device writes a sample under the same lock
            values = [float(self._state[i]) for i in range(5)]
        omega = None if math.isnan(values[3]) else values[3]
        return Sample(values[1], values[2], omega)

    def command(self, action: float | int) -> None:
        self._command.value = float(action)

    def stop(self) -> None:
        if self._process is None:
            return
        self._command.value = float(self.off())
        self._stop.set()
        if self._results.poll(30.0):
            record = self._results.recv()
            if isinstance(record, dict):
                self.truth = Trajectory(**record)
        self._process.join(10.0)
        if self._process.is_alive():
            self._process.kill()
        self._process = None


def _simulate(spec, state, command, stop, results) -> None:
    """The device's process: the env stepped on the wall clock with the latest command."""
    try:
        from mjcyl.env import EllipticCylinderEnv
        from mjcyl.wrappers import AngleOnly, measured, sensed

        env_kwargs, sensor_noise, latency, angle_only, seed, period, steps = spec
        env = EllipticCylinderEnv(**env_kwargs)
        seen = sensed(env, sensor_noise, latency)
        if angle_only:
            seen = AngleOnly(seen)
        _, info = seen.reset(seed=seed)
        true = {"theta": [info["theta"]], "omega": [info["omega"]], "x": [info["x"]], "z": [info["z"]], "tau": []}
        first = time.perf_counter()
        _publish(state, first, measured(info), 0)
        results.send(first)
        cut = False  # by the plant (its contact broke, it diverged); the loop's stop is no cut
        for k in range(1, steps + 1):
            _wait_until(first + k * period)
            if stop.is_set():
                break
            value = command.value
            action: Any = (
                int(value) if env.action_type == "discrete" else np.array([value / env.action_scale], np.float32)
            )
            _, _, terminated, truncated, info = seen.step(action)
            _publish(state, time.perf_counter(), measured(info), k)
            true["tau"].append(info["tau"])
            if info["diverged"] or terminated:
                cut = True
                break
            for name in ("theta", "omega", "x", "z"):
                true[name].append(info[name])
            if truncated:
                break
        stop.wait(60.0)  # until the loop is done with it
        n = len(true["theta"])
        results.send(
            {
                "t": period * np.arange(n),
                **{name: np.array(true[name]) for name in ("theta", "omega", "x", "z")},
                "tau": np.array(true["tau"][: n - 1]),
                "theta_ref": env.theta_ref,
                "theta0": env.theta0,
                "tau_max": env.tau_max,
                "broke": env.broken,
                "episode_steps": steps if cut else len(true["tau"][: n - 1]),
                "diverged": bool(info["diverged"]),
            }
        )
    except Exception as error:  # said to the loop, which raises it
        results.send(f"{type(error).__name__}: {error}")


def _publish(state, t: float, reading: tuple, k: int) -> None:
    theta, omega = reading
    with state.get_lock():
        state[0] += 1
        state[1], state[2], state[3], state[4] = t, float(theta), math.nan if omega is None else float(omega), k
