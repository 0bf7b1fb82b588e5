"""`mjcyl run`: a controller on the wall clock against a device (mjcyl.realtime), beside the same
episode in simulation."""

from __future__ import annotations

import argparse

from mjcyl.commands.options import add_episode_options, plant_values, positive


def run(args: argparse.Namespace) -> int:
    import json

    from mjcyl.evaluate import as_printed, comparison, designed, evaluate
    from mjcyl.realtime import SimDevice, run_loop
    from mjcyl.timing import CONTROL_DT

    steps = round(args.duration / CONTROL_DT)
    env_kwargs = {
        "task": args.task, "theta0": args.theta0, "omega0": args.omega0, "theta_ref": args.theta_ref,
        "backend": args.backend,
    }  # fmt: skip
    env_kwargs.update(plant_values(args))
    sensor = {"sensor_noise": args.sensor_noise, "latency": args.latency, "angle_only": args.angle_only}
    env, controller = designed(
        args.controller, args.policy, args.action_type, not args.json, args.trust_policy, predict=args.predict,
        levels=args.levels, **sensor, **env_kwargs,
    )  # fmt: skip
    device = SimDevice({**env_kwargs, "action_type": env.action_type}, seed=args.seed, steps=steps, **sensor)
    loop = run_loop(device, controller, env.theta_ref, env.theta0, args.duration)
    simulated, _ = evaluate(
        args.controller, args.policy, env.action_type, False, args.trust_policy, predict=args.predict,
        seed=args.seed, levels=args.levels, episode_steps=steps, **sensor, **env_kwargs,
    )  # fmt: skip
    assert loop.truth is not None  # the simulated device keeps its record
    truth = {**loop.truth.metrics(), "steps": len(loop.truth.tau)}
    report = {"timing": loop.timing(), "stopped": loop.stopped, "device": truth, "simulation": as_printed(simulated)}
    if args.json:
        print(json.dumps(report))
        return 0 if loop.stopped is None else 1
    timing = loop.timing()
    print(
        f"{timing['ticks']} ticks of {1e3 * CONTROL_DT:g} ms on the wall clock against the simulated device "
        f"({args.backend}), {timing['misses']} deadlines missed" + (f"; stopped {loop.stopped}" if loop.stopped else "")
    )
    for name, head in (("jitter_ms", "tick lateness"), ("sample_age_ms", "sample age"), ("act_ms", "controller")):
        values = timing[name]
        if values["p50"] is not None:
            print(f"  {head:<14} p50 {values['p50']:.3f} ms, p99 {values['p99']:.3f} ms, max {values['max']:.3f} ms")
    print(comparison([("on the device", {**truth, "steps": truth["steps"]}), ("in simulation", simulated)]))
    return 0 if loop.stopped is None else 1


def add(sub: argparse._SubParsersAction) -> None:
    rn = sub.add_parser(
        "run",
        help="a controller at 100 Hz on the wall clock against a device (the simulated one: either backend in "
        "real time), with its timing",
        description="Call the controller every 10 ms on the wall clock against a device (--device sim: the env "
        "in real time in its own process, with the sensor options' noise and latency and the plant's actuator "
        "lag), stopping it safely (zero torque) on a state outside limits, a command that is no action or too "
        "many missed deadlines; print the ticks' lateness, the samples' age and the controller's time "
        "(p50 / p99 / max) and the episode's metrics beside the same episode in simulation.",
    )
    add_episode_options(rn)
    rn.add_argument("--device", default="sim", choices=["sim"], help="sim (default): the simulated device")
    rn.add_argument("--duration", type=positive, default=20.48, metavar="S", help="seconds (default 20.48)")
    rn.add_argument("--json", action="store_true", help="print one JSON object")
    rn.set_defaults(run=run)
