"""`mjcyl export`: a trained policy as ONNX, numpy alone or one C function (mjcyl.export)."""

from __future__ import annotations

import argparse
import sys

from mjcyl.commands.options import CREATES, folder

FORMATS = ("onnx", "numpy", "c")  # mjcyl.export's writers (here: parsing imports neither it nor torch)


def run(args: argparse.Namespace) -> int:
    from mjcyl import export
    from mjcyl.control.policy_file import TRUST_HINT, UnsafePolicyError, read_policy
    from mjcyl.control.shipped import BENCH, shipped_policy
    from mjcyl.control.trained import policy_actions
    from mjcyl.lab import NOMINAL
    from mjcyl.tasks import TASKS

    if args.policy == "robust" and args.controller != "dqn":
        raise ValueError("the shipped robust policies are DQNs: --policy robust goes with --controller dqn")
    algo = "td3" if args.controller == BENCH else args.controller  # the bench policy is a TD3 actor
    variant = "robust" if args.policy == "robust" else None if args.controller == "dqn" else args.controller
    path = shipped_policy(args.task, variant) if args.policy in (None, "robust") else args.policy
    try:
        model = read_policy(path)  # plain data only: there is no --trust-policy here
    except UnsafePolicyError as error:
        raise ValueError(f"{str(error).removesuffix('; ' + TRUST_HINT)}; export reads plain data only") from None
    if model.spec.algo != algo:
        raise ValueError(f"{str(path)!r} holds a {model.spec.algo.upper()} policy, not a {algo.upper()} one")
    net = export.network(model, NOMINAL.tau_max)
    out = folder(args, args.out)
    stem = (
        BENCH
        if args.controller == BENCH
        else f"{args.task}-{args.controller}" + ("-robust" if args.policy == "robust" else "")
    )
    task = TASKS[args.task]
    obs = export.check_states(net, task.theta0, task.theta_ref, NOMINAL.cylinder.speed_scale(NOMINAL.tau_max))
    reference = policy_actions(model, obs)
    unit = "actions differ" if net.output == "argmax" else "max |Δ| [τ_max]"
    print(
        f"{stem}: {net.algo.upper()}, {net.macs} multiply-accumulates, {net.parameter_bytes} bytes of weights;"
        f" each form against mjcyl's playing on {len(obs)} states ({unit}; µs for one inference, the median):"
    )
    own = export.latency(lambda o: policy_actions(model, o), obs)
    print(f"  {'torch':<6} {'(mjcyl playing it)':<24} {0:>10.3g} {own:>9.1f} µs")
    for form in args.format:
        if form == "onnx":
            written = export.to_onnx(net, out / f"{stem}.onnx")
        elif form == "numpy":
            written = export.to_numpy(net, out, stem)[0]
        else:
            written = export.to_c(net, out / f"{stem}.h")
        try:
            play = export.runner(form, net, written)
        except export.NoCompiler as error:  # the header is the product; the board's compiler builds it
            print(f"  {form:<6} {written.name:<24} not checked: {error}")
            continue
        gap = export.difference(net, play(obs), reference)
        print(f"  {form:<6} {written.name:<24} {gap:>10.3g} {export.latency(play, obs):>9.1f} µs")
    print(f"wrote {', '.join(args.format)} to {out.resolve()}", file=sys.stderr)
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    from mjcyl.control.shipped import TRAINED
    from mjcyl.tasks import TASKS

    ex = sub.add_parser(
        "export",
        help="a trained policy as ONNX, numpy alone or one C function, checked against mjcyl's playing",
        description="Write a trained policy (read as plain data: a file the safe reader refuses is refused) as "
        "ONNX (onnxruntime runs it), an .npz with a numpy-only forward function, and/or a C header with one "
        "function, mjcyl_policy(obs, &torque); each with the policy's input features folded in, from the reading "
        "(theta, omega, theta_ref) to the torque in N m. Each form is then played on 10 000 states of the task and "
        "compared with mjcyl's own playing of the policy (the C one compiled by the system's compiler).",
    )
    ex.add_argument(
        "--controller",
        required=True,
        choices=TRAINED,
        help="the policy's algorithm, or bench (the shipped bench policy)",
    )
    ex.add_argument(
        "--policy", metavar="ZIP", help="a policy .zip (default: the one shipped for the task); dqn: 'robust'"
    )
    ex.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    ex.add_argument("--format", nargs="+", choices=FORMATS, default=list(FORMATS), help="default all three")
    ex.add_argument("--out", default="export", metavar="DIR", help=f"where the files go (default export/; {CREATES})")
    ex.set_defaults(run=run)
