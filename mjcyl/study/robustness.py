"""`mjcyl robustness`: a controller designed for the nominal cylinder, played against cylinders and
sensors it was not designed for.

Every model-based part of the controller — SU's energy target and LQR, the DP's table, a policy's
input scaling, the predictor's model — is built for `NOMINAL`, the paper's ideal cylinder; only the
env is the true plant. Each case is one 2048-step episode, scored on the true θ:

- success: |θ − θ_ref| ≤ 0.02 rad from some time ≤ 3 s to the end of the 2048 steps;
- ISE and settling time (mjcyl.metrics);
- the oracle's ISE: the DP solved for that case's cylinder — its mass, axes, τ_max and losses —
  with full state, no noise and no actuator lag, played on the same backend. What keeps ~500
  oracles affordable, and what it costs in accuracy, measured:
  - no lag: a lag-free table solves in ~11 s, one with lag in ~200 s; at 5 ms the DP that knows the
    lag scores 1-3 % above the lag-free one (docs/realism-table.md), so the oracle is a floor;
  - ORACLE_GRID 401 x 201 instead of the DP's default 801 x 401: 2.2 s a solve instead of 10 s;
    its ISE is 3.2 % above the fine grid's on the nominal h2v and within 0.3 % on the other
    tasks and on a lab cylinder (18 g, 31 mm, 1.1 mN m, both losses) on all four.
  The two err in opposite directions; ratios to the oracle carry a few per cent of uncertainty.

Cases run on the study's executors (a local pool or Ray) and are stored as they finish, one JSON
per case in DIR/cells/: a rerun skips what is there, and cases that several controllers share
(the oracles) run once.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mjcyl.controller_names import OURS, absolute, is_import_path, is_valid, label, source_sha256
from mjcyl.lab import LAB, NOMINAL, SUCCESS_BY, TARGETS, LabSet, RandomTargets
from mjcyl.metrics import SETTLE_BAND
from mjcyl.study.cases import ORACLE_GRID, Case
from mjcyl.tasks import TASKS

SIGMA_OMEGA_PER_THETA = 25.0  # (rad/s)/rad: the sensor-noise sweep keeps the lab's ratio, 0.05 rad/s at 2 mrad

# One axis at a time, the others nominal, perfect sensing but on the sensor axes. The docs' study
# (scripts/robustness_study.py, docs/robustness.md) plays STUDY_SWEEPS; `mjcyl robustness` plays SWEEPS, those
# with the bench's wider sensor axes (issue 31): latency to 4 steps, and every latency with the lab's noise, and
# with the lab's noise on the angle alone (θ̇ from the nominal model's Kalman filter for a controller that reads it).
STUDY_SWEEPS: dict[str, tuple[float, ...]] = {
    "mass": (0.015, 0.0175, 0.020, 0.0225, 0.025),  # kg: ±25 %
    "a": (0.028, 0.030, 0.032, 0.034, 0.036),  # m
    "tau_max": (0.8e-3, 0.9e-3, 1.0e-3, 1.1e-3, 1.2e-3),  # N m: ±20 %
    "viscous": (0.0, 1e-5, 2e-5, 3e-5),  # N m s/rad
    "rolling_resistance": (0.0, 1e-4, 2e-4, 3e-4, 4e-4, 5e-4),  # m
    "sigma_theta": (0.0, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3),  # rad (σω = 25 σθ): 0 to 2.5 x the lab's
    "latency": (0, 1, 2, 3),  # control steps of 10 ms
    "actuator_lag": (0.0, 0.005, 0.01, 0.015, 0.02),  # s
}
SWEEPS: dict[str, tuple[float, ...]] = {
    **STUDY_SWEEPS,
    "latency": (0, 1, 2, 3, 4),  # control steps: 0-40 ms, RealAIGym's delay range
    "latency_noisy": (0, 1, 2, 3, 4),  # the same with the lab's sensor noise (mjcyl.lab.LAB)
    "latency_angle": (0, 1, 2, 3, 4),  # ... and the angle alone
}
UNITS = {
    "mass": "kg",
    "a": "m",
    "tau_max": "N m",
    "viscous": "N m s/rad",
    "rolling_resistance": "m",
    "sigma_theta": "rad",
    "latency": "steps",
    "latency_noisy": "steps",
    "latency_angle": "steps",
    "actuator_lag": "s",
    "torque_response": "",
    "torque_noise": "N m",
}


def run_case(case: Case) -> dict:
    """Play the case's episode and score it (runs in a worker: imports here)."""
    from mjcyl.control import Controller, DPController
    from mjcyl.control.dp import cached_solve
    from mjcyl.control.estimator import for_sensor
    from mjcyl.control.factory import native_action_type
    from mjcyl.env import EllipticCylinderEnv
    from mjcyl.rollout import rollout
    from mjcyl.trajectory import Trajectory
    from mjcyl.wrappers import AngleOnly, sensed

    controller: Controller
    if case.controller == "oracle":
        plant = case.true_plant()  # an oracle's case holds no lag: Case.oracle()
        env = EllipticCylinderEnv(
            task=case.task,
            backend=case.backend,
            plant=plant,
            episode_steps=case.steps,
            theta0=case.theta0,
            theta_ref=case.theta_ref,
            omega0=case.omega0,
        )
        solution = cached_solve(plant, env.theta0, env.theta_ref, shape=case.oracle_shape(), progress=False)
        controller = DPController(solution, plant)
        traj = rollout(env, controller)
    else:
        action_type = native_action_type(case.controller)
        env = EllipticCylinderEnv(
            task=case.task,
            backend=case.backend,
            plant=case.true_plant(),
            action_type=action_type,
            episode_steps=case.steps,
            disturbance=case.disturbance(),
            theta0=case.theta0,
            theta_ref=case.theta_ref,
            omega0=case.omega0,
        )
        try:
            controller = designed(case, action_type)
        except (ValueError, RuntimeError) as error:  # none for this case's start (a TVLQR with no plan): failed
            traj = Trajectory(
                t=np.zeros(1),
                theta=np.array([env.theta0]),
                omega=np.zeros(1),
                tau=np.zeros(0),
                x=np.zeros(1),
                z=np.zeros(1),
                theta_ref=env.theta_ref,
                theta0=env.theta0,
                tau_max=env.tau_max,
                episode_steps=env.episode_steps,
                failed=f"at its design: {error}",
            )  # charged as standing at the start throughout (mjcyl.metrics)
        else:
            carry = case.latency if case.predict else 0  # the nominal model's filter and predictor
            controller = for_sensor(controller, NOMINAL, action_type, case.angle_only, case.sigma_theta, carry)
            sensor = sensed(env, (case.sigma_theta, case.sigma_omega), case.latency)
            if case.angle_only:
                sensor = AngleOnly(sensor)
            traj = rollout(sensor, controller, seed=case.seed, tau_limit=NOMINAL.tau_max)  # what it was designed for
    metrics = traj.metrics()
    whole = len(traj.theta) == env.episode_steps + 1 and not traj.diverged and traj.broke is None
    settled = metrics["settling_time"]
    return {
        "key": case.key,
        "cell": case.to_dict(),
        "success": bool(whole and settled is not None and settled <= SUCCESS_BY),
        "ise": metrics["ise"],
        "settling_time": settled,
        "error_band": metrics["error_band"],
        "torque_variation": metrics["torque_variation"],
        "metrics": metrics,
        "act_ms": 1e3 * float(np.median(traj.act_seconds)) if traj.act_seconds.size else None,
        "steps": len(traj.tau),
        "broke": traj.broke,
        "diverged": traj.diverged,
        "failed": traj.failed,
        "trajectories": {},
    }


_DESIGNED: dict[tuple, object] = {}  # a worker's controllers, by what they were designed from
KEEP_DESIGNED = 8  # of them at most: a scorecard's random starts are 20 designs a task, played in turn


def designed(case: Case, action_type: str):
    """The case's controller, designed for the nominal cylinder and the case's start: made once per
    worker and design (a TVLQR plans, a DP solves, a policy loads), and reset by each rollout."""
    from mjcyl.control import Design
    from mjcyl.control.factory import build, resolve
    from mjcyl.control.shipped import TRAINED

    task = TASKS[case.task]
    task = task._replace(
        theta0=task.theta0 if case.theta0 is None else case.theta0,
        theta_ref=task.theta_ref if case.theta_ref is None else case.theta_ref,
        omega0=case.omega0,
    )
    what = (case.controller, case.policy, case.policy_sha256, case.source_sha256, task, action_type)
    if what not in _DESIGNED:
        if case.controller in TRAINED:  # a network: one thread, as the pool runs cases side by side
            import torch

            torch.set_num_threads(1)
        factory = resolve(case.controller, policy=case.policy, progress=False)
        if len(_DESIGNED) >= KEEP_DESIGNED:
            del _DESIGNED[next(iter(_DESIGNED))]  # the oldest
        _DESIGNED[what] = build(factory, Design(task, NOMINAL, action_type))
    return _DESIGNED[what]


def designed_for(controller: str, task: str, policy: str | Path | None) -> dict[str, str | bool | None]:
    """The fields every case of a controller on a task shares: the controller (anyone's by its absolute
    path, found and built once here rather than in each worker), the policy it plays (a trained one's
    shipped file where none is named, so that its digest is in the key) and the digests."""
    if not is_valid(controller):
        raise ValueError(f"unknown controller {controller!r}; valid: {list(OURS)}, or MODULE:FACTORY")
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; valid: {sorted(TASKS)}")
    from mjcyl.control.shipped import BENCH, CONTINUOUS, TRAINED, shipped_policy

    if policy is not None and controller not in TRAINED:
        raise ValueError(f"--policy is for the trained controllers ({', '.join(TRAINED)})")
    if policy == "robust" and controller != "dqn":
        raise ValueError("the shipped robust policies are DQNs: --policy robust goes with --controller dqn")
    if policy in ("robust", BENCH) or (policy is None and controller in (*CONTINUOUS, BENCH)):
        policy = shipped_policy(task, policy or controller)
    if policy is not None and not Path(policy).is_file():
        raise FileNotFoundError(f"policy file {str(policy)!r} not found")
    if is_import_path(controller):
        from mjcyl.control import Design
        from mjcyl.control.factory import build, load_factory, native_action_type

        controller = absolute(controller)
        build(load_factory(controller), Design(TASKS[task], NOMINAL, native_action_type(controller)))
    return {
        "controller": controller,
        "policy": None if policy is None else str(policy),
        "policy_sha256": policy_digest(policy),
        "source_sha256": source_sha256(controller),
    }


def policy_digest(path: str | Path | None) -> str | None:
    return None if path is None else hashlib.sha256(Path(path).read_bytes()).hexdigest()


def sweep_case(controller: str, task: str, backend: str, axis: str, value: float, **common) -> Case:
    """The case of one sweep point: the axis at `value`, everything else nominal."""
    if axis == "sigma_theta":
        return Case(controller, task, backend, sigma_theta=value, sigma_omega=SIGMA_OMEGA_PER_THETA * value, **common)
    if axis == "latency":
        return Case(controller, task, backend, latency=int(value), **common)
    if axis in ("latency_noisy", "latency_angle"):
        sigma_theta, sigma_omega = LAB.sensor_noise
        angle_only = axis == "latency_angle"
        return Case(
            controller,
            task,
            backend,
            latency=int(value),
            sigma_theta=sigma_theta,
            sigma_omega=sigma_omega,
            angle_only=angle_only,
            **common,
        )
    if axis == "torque_response":
        return Case(controller, task, backend, torque_response=float(value), **common)
    if axis == "torque_noise":
        return Case(controller, task, backend, torque_noise=float(value), **common)
    plant = ((axis, float(value)),) if value != getattr(NOMINAL, axis) else ()  # nominal: the same case as others
    return Case(controller, task, backend, plant=plant, **common)


def lab_cases(controller: str, task: str, backend: str, lab: LabSet = LAB, **common) -> list[Case]:
    sigma_theta, sigma_omega = lab.sensor_noise
    return [
        Case(
            controller,
            task,
            backend,
            plant=(*sorted(values.items()), ("actuator_lag", lab.actuator_lag)),
            sigma_theta=sigma_theta,
            sigma_omega=sigma_omega,
            latency=lab.latency,
            seed=i,
            **common,
        )
        for i, values in enumerate(lab.cylinders())
    ]


def target_cases(controller: str, task: str, backend: str, targets: RandomTargets = TARGETS, **common) -> list[Case]:
    """The random-target set's cases: each triple's cylinder (its actuator lag included), start and
    target, with the set's sensor."""
    sigma_theta, sigma_omega = targets.sensor_noise
    return [
        Case(
            controller,
            task,
            backend,
            plant=tuple(sorted(triple.cylinder.items())),
            sigma_theta=sigma_theta,
            sigma_omega=sigma_omega,
            latency=targets.latency,
            seed=i,
            theta0=triple.theta0,
            theta_ref=triple.theta_ref,
            omega0=triple.omega0,
            **common,
        )
        for i, triple in enumerate(targets.triples())
    ]


def robustness(
    controller: str,
    task: str,
    backend: str,
    out: Path,
    policy: str | Path | None = None,
    predict: bool = False,
    lab: LabSet = LAB,
    lab_size: int | None = None,
    sweeps: dict[str, tuple[float, ...]] | None = None,
    targets: int = 0,
    target_set: RandomTargets = TARGETS,
    executor: str = "local",
    workers: int = 1,
    address: str | None = None,
    progress: bool = True,
) -> dict:
    """Run (or read back from `out`) every case of the study for one controller, task and backend,
    and return the summary: each sweep point and the lab set's and random-target set's rates and cases
    (see module doc). `lab_size` plays the first that many of `lab`'s cylinders (default all), `targets`
    the first that many of `target_set`'s triples (default none); `sweeps` replaces SWEEPS."""
    from mjcyl.study.cells import load_cell
    from mjcyl.study.executors import run_cells

    common = designed_for(controller, task, policy)
    controller = str(common.pop("controller"))
    sweeps = SWEEPS if sweeps is None else sweeps
    common["predict"] = predict
    points = [
        (axis, value, sweep_case(controller, task, backend, axis, value, **common))
        for axis, values in sweeps.items()
        for value in values
    ]
    lab_run = lab_cases(controller, task, backend, lab, **common)[:lab_size]
    target_run = target_cases(controller, task, backend, target_set, **common)[:targets]
    played = [case for *_, case in points] + lab_run + target_run
    cases = list({c.key: c for c in [*played, *(c.oracle() for c in played)]}.values())
    labels = _labels(points, lab_run, target_run)
    if progress:
        print(cost_line(cases, Path(out), workers, backend), file=sys.stderr)
    desc = f"robustness {controller} {task} {backend}"
    counts = run_cells(
        cases, Path(out), executor, workers, address, progress, work=run_case, desc=desc, describe=_describe(labels)
    )
    if counts["failed"]:
        raise RuntimeError("cases failed (a rerun retries them):\n  " + "\n  ".join(counts["failed"]))
    results = {c.key: load_cell(Path(out) / "cells" / f"{c.key}.json", trajectories=False) for c in cases}

    def scored(case: Case) -> dict:
        r, oracle = results[case.key], results[case.oracle().key]
        return {
            "success": r["success"],
            "ise": r["ise"],
            "settling_time": r["settling_time"],
            "error_band": r["error_band"],  # max |e| over the last 5 s: how near a failure came
            "torque_variation": r.get("torque_variation"),  # None in cases stored before it was measured
            "torque_step_std": r.get("metrics", {}).get("torque_step_std"),  # std(Δτ)/τ_max, RealAIGym's smoothness
            "failed": r.get("failed"),  # why the controller failed the episode, where it did
            "broke": r.get("broke"),  # "airborne" or "slipping" where the contact broke
            "oracle_ise": oracle["ise"],
            "oracle_broke": oracle.get("broke"),
        }

    summary: dict = {
        "controller": controller,
        "policy": common["policy"],
        "predict": predict,
        "task": task,
        "backend": backend,
        "nominal": {k: v for k, v in NOMINAL.to_dict().items() if k != "g"},
        "success": f"|theta - theta_ref| <= {SETTLE_BAND} rad from some time <= {SUCCESS_BY} s to the end",
        "oracle": f"the DP ({ORACLE_GRID[0]} x {ORACLE_GRID[1]}; a random target's with more θ nodes for its span) "
        "solved for the case's cylinder without its actuator lag; full state, no noise",
        "sweeps": [{"axis": axis, "value": value, **scored(case)} for axis, value, case in points],
    }
    if lab_run:
        rows = [scored(case) for case in lab_run]
        summary["lab_set"] = {
            "n": len(lab_run),
            "seed": lab.seed,
            "ranges": {name: [low, high] for name, low, high in lab.ranges},
            "sensor_noise": list(lab.sensor_noise),
            "latency": lab.latency,
            "actuator_lag": lab.actuator_lag,
            **_rates(rows),
            # each cylinder's case, as the sweeps' points: what a reader re-scores without the cells
            "cases": [{"cylinder": dict(case.plant), **row} for case, row in zip(lab_run, rows, strict=True)],
        }
    if target_run:
        rows = [scored(case) for case in target_run]
        summary["targets"] = {
            "n": len(target_run),
            "seed": target_set.seed,
            "ranges": {name: [low, high] for name, low, high in target_set.ranges},
            "reach": target_set.reach,
            "omega_max": target_set.omega_max,
            "sensor_noise": list(target_set.sensor_noise),
            "latency": target_set.latency,
            **_rates(rows),
            "broke": sum(row["broke"] is not None for row in rows),
            "oracle_broke": sum(row["oracle_broke"] is not None for row in rows),
            "cases": [
                {
                    "cylinder": dict(case.plant),
                    "theta0": case.theta0,
                    "omega0": case.omega0,
                    "theta_ref": case.theta_ref,
                    **row,
                }
                for case, row in zip(target_run, rows, strict=True)
            ],
        }
    return summary


# s of CPU a case takes in a worker, measured (h2v, DQN and SU; the first case of a worker adds its imports):
# an oracle (its DP solve, 401 x 201, and the episode) or a controller's episode, by backend
CASE_SECONDS = {
    ("oracle", "analytic"): 6.0,
    ("oracle", "mujoco"): 10.0,
    ("play", "analytic"): 3.0,
    ("play", "mujoco"): 4.5,
}


def case_seconds(case: Case) -> float:
    return CASE_SECONDS["oracle" if case.controller == "oracle" else "play", case.backend]


def cost_line(cases: list[Case], out: Path, workers: int, backend: str) -> str:
    """What a run will cost, said before it starts: the cases still to run, their estimated time, and how
    to ask for less."""
    from mjcyl.study.executors import duration, pending, wall_estimate

    todo = pending(cases, out)
    if not todo:
        return f"robustness: all {len(cases)} cases are stored in {str(out)!r} already; reading them back"
    oracles = sum(case.controller == "oracle" for case in todo)
    stored = f"; {len(cases) - len(todo)} stored already" if len(todo) < len(cases) else ""
    seconds = {what: duration(CASE_SECONDS[what, backend]).removeprefix("about ") for what in ("oracle", "play")}
    return (
        f"robustness: {len(todo)} cases to run ({len(todo) - oracles} episodes, {oracles} oracles{stored}), "
        f"{duration(wall_estimate(todo, workers, case_seconds))} on {workers} worker(s) (estimated for idle cores: an "
        f"episode ~{seconds['play']}, an oracle ~{seconds['oracle']} on {backend}); for a smaller run: --lab-size 10, "
        "--axes mass latency, or --lab-size 0 for the sweeps alone"
    )


def _rates(rows: list[dict]) -> dict:
    """A set's figures over its cases' scores: the share of successes, the ISE's ratio to each case's
    oracle (median, p90), which cases failed and the median torque variation."""
    ratio = np.array([row["ise"] / row["oracle_ise"] for row in rows])
    return {
        "success_rate": float(np.mean([row["success"] for row in rows])),
        "ise_ratio_median": float(np.median(ratio)),
        "ise_ratio_p90": float(np.percentile(ratio, 90)),
        "failed": [i for i, row in enumerate(rows) if not row["success"]],
        "torque_variation_median": _median([row["torque_variation"] for row in rows]),
        "torque_step_std_median": _median([row["torque_step_std"] for row in rows]),
    }


def _labels(points: list[tuple[str, float, Case]], lab_run: list[Case], target_run: list[Case]) -> dict[str, str]:
    """What each case is, for the progress bar: its sweep point, lab cylinder or random target, and the
    oracles' too."""
    labels: dict[str, str] = {}
    for axis, value, case in points:
        nominal = not case.plant and not case.sigma_theta and not case.latency and case.disturbance() is None
        labels.setdefault(case.key, "nominal" if nominal else f"{axis} {value:g} {UNITS[axis]}")
    for i, case in enumerate(lab_run):
        labels[case.key] = f"lab cylinder {i}"
    for i, case in enumerate(target_run):
        labels[case.key] = f"random target {i}"
    for case in [*(c for *_, c in points), *lab_run, *target_run]:
        oracle = case.oracle()
        labels.setdefault(oracle.key, "oracle, nominal" if not oracle.plant else f"oracle, {labels[case.key]}")
    return labels


def _describe(labels: dict[str, str]) -> Callable[[Case], str]:
    return lambda case: labels.get(case.key, case.key)


def table(summary: dict) -> str:
    """The summary as a readable table."""
    name = label(summary["controller"]) + (f" ({summary['policy']})" if summary.get("policy") else "")
    lines = [
        f"{name} designed for the nominal cylinder, on {summary['task']} ({summary['backend']})"
        + (", late readings carried to now by the nominal model" if summary.get("predict") else ""),
        f"  success: {summary['success']}; oracle: {summary['oracle']}",
        f"  {'axis':<19}{'value':>10}  {'success':>7}{'ISE':>10}{'x oracle':>10}{'settling [s]':>14}{'variation':>11}"
        f"{'std(Δτ)/τmax':>13}",
    ]
    for row in summary["sweeps"]:
        settling = "never" if row["settling_time"] is None else f"{row['settling_time']:.2f}"
        variation = row.get("torque_variation")
        lines.append(
            f"  {row['axis']:<19}{row['value']:>10.4g}  {'yes' if row['success'] else 'NO':>7}"
            f"{row['ise']:>10.4g}{row['ise'] / row['oracle_ise']:>10.2f}{settling:>14}"
            + (f"{variation:>11.1f}" if variation is not None else f"{'–':>11}")
            + (f"{row['torque_step_std']:>13.3f}" if row.get("torque_step_std") is not None else f"{'–':>13}")
        )
    lab = summary.get("lab_set")
    if lab:
        lines.append(
            f"  lab set (seed {lab['seed']}, {lab['n']} cylinders, noise {lab['sensor_noise'][0]:g} rad /"
            f" {lab['sensor_noise'][1]:g} rad/s,"
            f" latency {lab['latency']} step, lag {lab['actuator_lag'] * 1e3:g} ms): success {lab['success_rate']:.0%},"
            f" ISE / oracle median {lab['ise_ratio_median']:.2f}, p90 {lab['ise_ratio_p90']:.2f}"
            + (
                f", torque variation median {lab['torque_variation_median']:.0f} tau_max"
                if lab.get("torque_variation_median") is not None
                else ""
            )
            + (
                f", std(Δτ)/τ_max median {lab['torque_step_std_median']:.3f}"
                if lab.get("torque_step_std_median") is not None
                else ""
            )
        )
    targets = summary.get("targets")
    if targets:
        lines.append(
            f"  random targets ({targets['n']} cylinders, starts and targets up to {targets['reach']:.3g} rad away, the"
            f" lab's sensor): success {targets['success_rate']:.0%}, ISE / oracle median"
            f" {targets['ise_ratio_median']:.2f}, p90 {targets['ise_ratio_p90']:.2f}, std(Δτ)/τ_max median"
            f" {targets['torque_step_std_median']:.3f}, contact broken in"
            f" {targets['broke']} (the oracle's in {targets['oracle_broke']})"
        )
    return "\n".join(lines)


def _median(values: list) -> float | None:
    """The median, or None where some case was stored before the value was measured."""
    return None if any(v is None for v in values) else float(np.median(values))
