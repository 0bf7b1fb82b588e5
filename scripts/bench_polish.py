"""Polish a bench policy by evolution strategies on drawn episodes, with the torque's smoothness in the
objective (mjcyl.training.es; docs/bench-controller.md, "What has been tried"):

    python scripts/bench_polish.py RUN/best.zip --out polished.zip [--smooth-weight 20] [--generations 200]
                                   [--directions 8] [--horizon 1.5] [--seed 0]

Each generation plays 2 × directions + 1 versions of the actor on the same 16 episodes drawn as the bench
config draws them (cylinders of its ranges, noise none or up to twice the lab's, 0-4 steps late, random
starts and targets; new draws each generation), scores each by ES's objective plus smooth-weight × Σ (Δa)²
Δt, and steps the actor's mean. Every 10 generations the mean is scored on 128 fixed held-out draws
(success: within 0.02 rad from 3 s on; the median ISE; the median std(Δτ)/τ_max over the episode) and
saved as OUT with -g<generation> before its suffix; the last one is OUT. It reads the run's file with
stable-baselines3's load, which unpickles it: polish your own runs only.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import TD3

from mjcyl.env import make_plant
from mjcyl.lab import SUCCESS_BY
from mjcyl.metrics import SETTLE_BAND
from mjcyl.tasks import get_task
from mjcyl.timing import CONTROL_DT
from mjcyl.training.config import get_config
from mjcyl.training.es import ActorEpisodes, SearchGradient

TRAIN_DRAWS, TEST_DRAWS = 16, 128  # episodes per policy each generation; the held-out ones
TEST_SEED = 100_000  # the held-out draws' generation: far from any training generation's


def line(figures: tuple[float, float, float]) -> str:
    return "success {:.3f}, ISE median {:.3f}, std(Δτ)/τ_max median {:.4f}".format(*figures)


def held_out(episodes: ActorEpisodes, w: np.ndarray, steps: int) -> tuple[float, float, float]:
    """The mean policy w on the held-out draws: success share, median ISE, median std(Δτ)/τ_max."""
    episodes.generation = TEST_SEED
    one = SearchGradient(w, 1, 1.0, 1.0, 0, episodes.segments)
    one.ask()
    theta = episodes.play_around(w, one.factors, 0.0)[:, -1]  # σ 0: every version is w; the last
    e = np.abs(theta - episodes.refs)
    late = CONTROL_DT * np.arange(theta.shape[0]) >= SUCCESS_BY - 1e-9
    success = float(np.mean(np.all(e[late] <= SETTLE_BAND, axis=0)))
    ise = float(np.median(CONTROL_DT * np.sum(e * e, axis=0)))
    step_std = float(np.median(np.sqrt(episodes.roughness[-1] / (steps * CONTROL_DT))))
    return success, ise, step_std


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", type=Path, help="a bench run's best.zip (mjcyl train --config bench)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--smooth-weight", type=float, default=20.0, help="per τ_max² s of Σ (Δa)² Δt")
    parser.add_argument("--generations", type=int, default=200)
    parser.add_argument("--directions", type=int, default=8, help="antithetic pairs a generation")
    parser.add_argument("--horizon", type=float, default=1.5, help="episodes of this many times 3 s")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = get_config("bench")
    model = TD3.load(args.policy, device="cpu")
    if getattr(model, "mjcyl", {}).get("config") != "bench":
        raise SystemExit(f"{args.policy}: not a bench config's policy")
    task, plant = get_task(model.mjcyl["task"]), make_plant(None)
    steps = round(args.horizon * SUCCESS_BY / CONTROL_DT)
    draws = config.env_kwargs()
    train = ActorEpisodes(model, task, plant, (0,), steps, config.previous_action, draws, TRAIN_DRAWS)
    test = ActorEpisodes(model, task, plant, (0,), steps, config.previous_action, draws, TEST_DRAWS)
    es = SearchGradient(train.weights, args.directions, config.es_sigma, config.es_learning_rate, args.seed,
                        train.segments)  # fmt: skip
    start = time.perf_counter()
    print(f"generation 0: {line(held_out(test, es.w, steps))}")
    for generation in range(1, args.generations + 1):
        train.generation = args.seed * 1_000_000 + generation - 1  # its draws
        es.ask()
        angles = train.play_around(es.w, es.factors, es.sigma)
        es.tell(train.score(angles, config.es_hold_weight, args.smooth_weight)[:-1])
        if generation % 10 and generation < args.generations:
            continue
        seconds = time.perf_counter() - start
        print(f"generation {generation} ({seconds:.0f} s): {line(held_out(test, es.w, steps))}", flush=True)
        train.load(es.w)
        path = args.out if generation == args.generations else args.out.with_stem(f"{args.out.stem}-g{generation}")
        model.save(path)


if __name__ == "__main__":
    main()
