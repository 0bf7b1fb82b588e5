"""Evaluate a controller on one episode of a task: the metrics, with what was run, and the trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjcyl.control.base import Controller, Design
from mjcyl.control.estimator import for_sensor
from mjcyl.control.factory import build, native_action_type, resolve
from mjcyl.control.shipped import TRAINED, policies_folder
from mjcyl.controller_names import label
from mjcyl.env import EllipticCylinderEnv
from mjcyl.metrics import SETTLE_BAND
from mjcyl.rollout import Trajectory, rollout
from mjcyl.timing import CONTROL_DT
from mjcyl.wrappers import AngleOnly
from mjcyl.wrappers import sensed as with_sensor

UNITS = {
    "ise": "rad² s",
    "itse": "rad² s²",
    "settling_time": "s",
    "error_band": "rad",
    "overshoot": "rad",
    "effort": "N m s",
    "switches": "",
    "torque_variation": "τ_max",
}
# s: a settling time this close to the episode's end is printed as "never": that it stays is not seen
# (a sample or two inside the band at the end, as the metric counts it, shows no hold)
LAST_SECOND = 1.0


def evaluate(
    controller: str,
    policy: str | Path | None = None,
    action_type: str | None = None,
    progress: bool = True,
    trust_policy: bool = False,
    sensor_noise: tuple[float, float] | None = None,
    latency: int = 0,
    angle_only: bool = False,
    predict: bool = False,
    seed: int = 0,
    levels: int = 3,
    **env_kwargs,
) -> tuple[dict, Trajectory]:
    """One episode of `controller` (one of ours, "su", "dp", "dqn", "sac", "td3", "ppo", or anyone's,
    MODULE:FACTORY: mjcyl.control.factory) in EllipticCylinderEnv(**env_kwargs) (task, backend, plant or
    any of its values: the env's defaults where not given); the controller's design is the env's.
    action_type defaults to the controller's own (SU: continuous torque, as the paper; DP and DQN: the
    three discrete actions; anyone's: torques).
    A DQN policy file is read as plain data, or with `trust_policy` unpickled (mjcyl.control.trained).
    The controller acts on what the sensor gives: `sensor_noise` (σθ rad, σω rad/s) and `latency`
    (control steps) as mjcyl.wrappers has them, drawn from `seed`; with `angle_only` the sensor gives θ
    alone and a Kalman filter on the env's plant estimates θ̇ for the controller (mjcyl.control.estimator,
    weighing the angle by the noise's σθ, or 1e-4 rad without noise); with `predict` the controller
    acts on the delayed reading carried to now through the plant's map under the torques commanded
    since (a Smith predictor). The DP takes `levels` torque levels (more than 3 play continuous
    torques). The metrics are on the true state."""
    env, policy_controller = designed(
        controller, policy, action_type, progress, trust_policy, sensor_noise, latency, angle_only, predict, levels,
        **env_kwargs,
    )  # fmt: skip
    action_type = env.action_type
    sensed = with_sensor(env, sensor_noise, latency)
    if angle_only:
        sensed = AngleOnly(sensed)
    traj = rollout(sensed, policy_controller, seed=seed)
    result = {
        "controller": controller,
        "task": env.task,
        "backend": env.backend.name,
        "action_type": action_type,
        **{k: v for k, v in env.plant.to_dict().items() if k != "g"},
        "tau_max": env.tau_max,
        "theta0": env.theta0,
        "omega0": env.omega0,
        "theta_ref": env.theta_ref,
        "sensor_noise": list(sensor_noise) if sensor_noise is not None else None,
        "latency": latency,
        "angle_only": angle_only,
        "predict": predict,
        "seed": seed,
        **({"levels": levels} if controller == "dp" else {}),
        "steps": len(traj.tau),
        "diverged": traj.diverged,
        "failed": traj.failed,
        "act_ms": _act_ms(traj),
        **_contact(traj),
        **traj.metrics(),
    }
    if controller in TRAINED:  # the file played, shipped or given (Estimated wraps the controller)
        from mjcyl.control.trained import ActorController, DQNController

        trained = getattr(policy_controller, "controller", policy_controller)
        assert isinstance(trained, DQNController | ActorController)  # make_controller: load_policy's, for these
        result["policy"] = str(trained.path)
    return result, traj


def designed(
    controller: str,
    policy: str | Path | None = None,
    action_type: str | None = None,
    progress: bool = True,
    trust_policy: bool = False,
    sensor_noise: tuple[float, float] | None = None,
    latency: int = 0,
    angle_only: bool = False,
    predict: bool = False,
    levels: int = 3,
    **env_kwargs,
) -> tuple[EllipticCylinderEnv, Controller]:
    """The env (without its sensor) and the controller that `evaluate` plays in it: designed for the
    env's plant, with the estimator or predictor that the sensor options ask for (see evaluate)."""
    factory = resolve(controller, policy=policy, progress=progress, trust_policy=trust_policy, levels=levels)
    native = "continuous" if controller == "dp" and levels != 3 else native_action_type(controller)
    env = EllipticCylinderEnv(action_type=action_type or native, **env_kwargs)
    policy_controller = build(factory, Design.of(env))
    sigma_theta = sensor_noise[0] if sensor_noise else 0.0
    carry = latency if predict else 0
    return env, for_sensor(policy_controller, env.plant, env.action_type, angle_only, sigma_theta, carry)


def as_printed(result: dict) -> dict:
    """The result as evaluate, render and demo print and write it: a settling time within the episode's
    last LAST_SECOND is None ("never"), and `settling_note` says why an episode has none (None where it
    settled). The metric itself (mjcyl.metrics: from when |e| stays within the band to the end) is not
    changed."""
    settling, end = result.get("settling_time"), result["steps"] * CONTROL_DT
    if "settling_note" in result:  # printed already
        return result
    if settling is None:
        return {**result, "settling_note": f"outside {SETTLE_BAND:g} rad at the end"}
    if settling > end - LAST_SECOND + 1e-9:
        note = f"within {SETTLE_BAND:g} rad only from {settling:.2f} s, in the episode's last {LAST_SECOND:g} s"
        return {**result, "settling_time": None, "settling_note": note}
    return {**result, "settling_note": None}


def policy_label(path: str) -> str:
    """A policy file as a header names it: "shipped h2v.zip", "robust DQN, shipped h2v-robust.zip", or
    the path as given."""
    file = Path(path)
    if file.parent.resolve() != policies_folder().resolve():
        return str(path)
    return f"{'robust DQN, ' if file.stem.endswith('-robust') else ''}shipped {file.name}"


def _act_ms(traj: Trajectory) -> dict | None:
    """ms the controller took per step: the median and the most (the control period is 10 ms)."""
    if not traj.act_seconds.size:
        return None
    return {"median": 1e3 * float(np.median(traj.act_seconds)), "max": 1e3 * float(traj.act_seconds.max())}


def _contact(traj: Trajectory) -> dict:
    """The first contact that was not rolling ("rolling" if none) and the step it came at."""
    for step, info in enumerate(traj.info, 1):
        if info.get("contact", "rolling") != "rolling":
            return {"contact": info["contact"], "contact_step": step}
    return {"contact": "rolling", "contact_step": None}


def table(result: dict) -> str:
    """The result as a readable table (its settling time as_printed)."""
    result = as_printed(result)
    played = f" ({policy_label(result['policy'])})" if result.get("policy") else ""
    head = (
        f"{label(result['controller'])}{played} on {result['task']} ({result['backend']}, "
        f"{result['action_type']} actions): "
        f"m {1e3 * result['mass']:g} g, a {1e3 * result['a']:g} mm, b {1e3 * result['b']:g} mm, "
        f"tau_max {result['tau_max']:g} N m, theta {result['theta0']:.4f} -> {result['theta_ref']:.4f} rad, "
        f"{result['steps']} steps"
    )
    realism = realism_text(result)
    lines = [head] + ([f"  plant: {realism}"] if realism else [])
    if result.get("sensor_noise") or result.get("latency") or result.get("angle_only"):
        noise = result.get("sensor_noise") or (0.0, 0.0)
        lines.append(
            f"  sensor: noise {noise[0]:g} rad, {noise[1]:g} rad/s; latency {result.get('latency', 0)} steps; "
            + ("angle only (θ̇ from a Kalman filter); " if result.get("angle_only") else "")
            + ("carried to now by the model; " if result.get("predict") else "")
            + f"seed {result.get('seed', 0)}"
        )
    if result.get("contact", "rolling") != "rolling":
        lines.append(f"  the contact stopped rolling: {result['contact']} at step {result['contact_step']}")
    for name, unit in UNITS.items():
        value = result[name]
        text = f"never ({result['settling_note']})" if value is None else f"{value:.4g}"
        lines.append(f"  {name:<14} {text:>10} {unit}")
    if result["diverged"]:
        lines.append("  the episode diverged (non-finite state or |omega| > 1000 rad/s)")
    if result.get("failed"):
        lines.append(f"  the controller failed {result['failed']}: the episode ended there")
    if result.get("act_ms"):
        ms = result["act_ms"]
        lines.append(f"  the controller took {ms['median']:.3g} ms a step (median; at most {ms['max']:.3g} ms)")
    return "\n".join(lines)


def realism_text(result: dict) -> str:
    """The plant's values that differ from the ideal one, as text ('' for the ideal plant)."""
    from analytic import Plant

    ideal = Plant()
    units = {
        "viscous": "N m s/rad",
        "rolling_resistance": "m",
        "friction": "",
        "actuator_lag": "s",
        "tau_rate_max": "N m/s",
        "magnet_angle": "rad",
    }
    parts = [
        f"{name} {result[name]:g} {unit}".rstrip()
        for name, unit in units.items()
        if name in result and result[name] != getattr(ideal, name)
    ]
    if result.get("actuation", "torque") != "torque":
        parts.insert(0, f"actuation {result['actuation']}")
    return ", ".join(parts)


def comparison(rows: list[tuple[str, dict]]) -> str:
    """Rows of (label, metrics) side by side: ISE, ITSE, settling time, error band and torque
    variation; None prints as '–' (the paper gives no ISE for v2v and v2h, nor any variation) or
    'never' (settling; an episode's metrics as_printed)."""
    columns = (
        ("ise", "ISE [rad² s]", "{:.3f}"),
        ("itse", "ITSE [rad² s²]", "{:.3f}"),
        ("settling_time", "settling [s]", "{:.2f}"),
        ("error_band", "band [rad]", "{:.4f}"),
        ("torque_variation", "variation/τmax", "{:.0f}"),
    )
    width = max(len(name) for name, _ in rows) + 2
    lines = [" " * width + "".join(f"{head:>16}" for _, head, _ in columns)]
    for name, metrics in rows:
        metrics = as_printed(metrics) if "steps" in metrics else metrics  # an episode's, not the paper's
        cells = []
        for key, _, fmt in columns:
            value = metrics.get(key)
            cells.append(fmt.format(value) if value is not None else ("never" if key == "settling_time" else "–"))
        lines.append(f"{name:<{width}}" + "".join(f"{cell:>16}" for cell in cells))
    return "\n".join(lines)
