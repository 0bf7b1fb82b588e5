"""Training speed: env steps/s of the training envs, and wall time and env steps to the criterion
(the greedy policy beats the paper's DQN, mjcyl.paper) per task, config and seed.

    python scripts/bench_train.py                          # fast, all tasks, seed 0
    python scripts/bench_train.py --seeds 0 1 2 3 4        # the spread over seeds
    python scripts/bench_train.py --configs paper --tasks h2v --seeds 0 1 2
    python scripts/bench_train.py --envs-only              # just the env steps/s
    python scripts/bench_train.py --profile bench          # where a config's training time goes

Each run writes its folder under --out (default runs/bench/); a table goes to stdout and, with
--json FILE, every summary to FILE.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np

from mjcyl.env import make_plant
from mjcyl.tasks import TASKS, get_task
from mjcyl.training import CONFIGS, get_config, train
from mjcyl.training.train import make_vec_env

# (share's name, the function whose cumulative time it is: a file's path ends so, its name): a training's parts
PARTS = (
    ("gradient steps (the algorithm's train())", ("td3.py", "sac.py", "dqn.py", "ppo.py"), "train"),
    ("env steps (the vector env's step)", ("vec_monitor.py",), "step_wait"),
    ("evaluations (best.zip's episodes)", ("callbacks.py",), "evaluate"),
    ("the plant's advance, in env steps and evaluations", ("analytic/plant.py",), "advance"),
)


def env_steps_per_second(config_name: str, backend: str, seconds: float = 3.0) -> float:
    """Random actions through the config's training envs (no learning): the env side of the cost."""
    config = get_config(config_name)
    plant = make_plant(None, mass=0.020, a=0.034, b=0.026, tau_max=1e-3)
    venv = make_vec_env(config, get_task("h2v"), backend, plant)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        if config.algo == "dqn":
            venv.step(rng.integers(0, 3, venv.num_envs))
        else:
            venv.step(rng.uniform(-1.0, 1.0, (venv.num_envs, 1)).astype(np.float32))
        steps += venv.num_envs
    return steps / (time.perf_counter() - start)


def profile(config_name: str, task: str, timesteps: int) -> None:
    """Train `config_name` on `task` for `timesteps` env steps under cProfile and print each part's
    share of the wall time: what a faster plant step could buy at most is 1 / (1 − its share). The
    warm-up without gradient steps is cut to a tenth of the run, so the shares are a long run's."""
    config = get_config(config_name)
    config = config.replace(learning_starts=min(config.learning_starts, timesteps // 10))
    with tempfile.TemporaryDirectory() as out:
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.runcall(train, task, "analytic", config, 0, timesteps, Path(out), progress=False)
        wall = time.perf_counter() - start
    stats = pstats.Stats(profiler)
    shares = []
    for _label, files, wanted in PARTS:
        seconds = [
            ct
            for (file, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.stats.items()  # type: ignore[attr-defined]
            if name == wanted and file.endswith(files)
        ]
        shares.append(max(seconds, default=0.0) / wall)  # the outermost such call holds the inner ones
    print(f"{config_name} on {task}, {timesteps:,} env steps: {wall:.1f} s, {timesteps / wall:,.0f} env steps/s")
    for (label, _files, _name), share in zip(PARTS, shares, strict=True):
        print(f"  {label:<52} {100 * share:5.1f} %")
    print(f"  a free plant step: at most {1 / (1 - shares[-1]):.2f} x faster training")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS), choices=sorted(TASKS))
    parser.add_argument("--configs", nargs="+", default=["fast"], choices=["fast", "paper"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    parser.add_argument("--timesteps", type=int, help="override the configs' budgets")
    parser.add_argument("--out", type=Path, default=Path("runs/bench"))
    parser.add_argument("--json", type=Path, help="write every run's summary here")
    parser.add_argument("--envs-only", action="store_true", help="only measure the envs' steps/s")
    parser.add_argument("--profile", metavar="CONFIG", choices=sorted(CONFIGS), help="where CONFIG's time goes")
    parser.add_argument("--profile-steps", type=int, default=20_000, help="env steps of the profiled run")
    parser.add_argument(
        "--stop-at-criterion",
        action="store_true",
        help="patience 0: stop once the paper is beaten (time-to-criterion only)",
    )
    args = parser.parse_args()
    if args.profile:
        profile(args.profile, args.tasks[0] if len(args.tasks) == 1 else "h2v", args.profile_steps)
        return

    print("env steps/s (random actions, no learning):")
    for config in args.configs:
        for backend in ("analytic", "mujoco"):
            n = get_config(config).n_envs
            print(f"  {config:<6} {backend:<9} {n:>3} envs  {env_steps_per_second(config, backend):>10,.0f}")
    if args.envs_only:
        return

    summaries = []
    header = f"{'config':<6} {'task':<4} {'seed':>4} {'criterion s':>11} {'at steps':>10} {'best ISE':>9} "
    header += f"{'settle s':>8} {'wall s':>7} {'steps/s':>8}"
    lines = [header]
    for config in args.configs:
        for task in args.tasks:
            for seed in args.seeds:
                out = args.out / f"{task}-{args.backend}-{config}-s{seed}"
                cfg = get_config(config)
                if args.stop_at_criterion and cfg.select == "metrics":
                    cfg = cfg.replace(patience=0)
                s = train(task, args.backend, cfg, seed, args.timesteps, out, progress=False)
                summaries.append(s)
                crit = s.get("criterion")
                best = s.get("best") or {}
                settle = best.get("settling_time")
                settle = float("nan") if settle is None else settle
                lines.append(
                    f"{config:<6} {task:<4} {seed:>4} {crit['wall_s'] if crit else 'never':>11} "
                    f"{crit['timesteps'] if crit else '-':>10} {best.get('ise', float('nan')):>9.4f} "
                    f"{settle:>8.2f} {s['wall_s']:>7.1f} {s['steps_per_s']:>8,.0f}"
                )
                print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(summaries, indent=1, default=str))


if __name__ == "__main__":
    main()
