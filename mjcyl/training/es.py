"""Evolution strategies on a trained actor: the second phase of `mjcyl train` for TD3 configs with
`es_directions` > 0, which polishes the swing-up on whole episodes.

Why (docs/training.md, "h2v and h2h: evolution strategies after TD3"): TD3's critic rates a change
of action one step at a time, the actor's own policy after it. On h2v the actor's back-swing is too
long (−0.33 rad, the DP's −0.19), and at the DP's switching state one step of +τ_max followed by the
actor's back-swing is worse than none, so the critic rates the earlier switch lower and the switch
only creeps by one-step gains below the critic's noise (best ISE 1.16-1.22 × the 21-level DP's
however TD3 was tuned). Evolution strategies (Salimans et al. 2017, "Evolution strategies as a
scalable alternative to reinforcement learning") perturb all of the actor's weights at once and
score each perturbed policy by whole episodes: an earlier switch with the full push after it is
seen as one change.

Each generation draws N directions ε_i over the weights w of the actor's layers (a rank-one u vᵀ on
each weight matrix, u and v standard normal, and Gaussian on each bias: the covariance of Gaussian
noise, so the same search gradient to first order, but the 2N + 1 policies share each layer's
product with w's matrix), plays w ± σ ε_i (antithetic pairs) and w itself, each on every sensor lag
the config trains with, from the task's start at rest for `es_horizon` × the paper's settling time
(the analytic backend: one numpy call steps them all), and scores each by the objective below,
averaged over the lags. Centred ranks of the scores (robust to their scale) give the search
gradient g = Σ_i (r_i⁺ − r_i⁻) ε_i / (2 N σ), and Adam steps w against it.

The objective, lower better, is the goals' own measure (issue 17) with the settle and hold as
hinges from t_s, 50 ms before the paper's settling time, on:

    Σ e² Δt  +  Σ_{t ≥ t_s} Δt [hold_weight · relu(|e| − HOLD) + SETTLE_WEIGHT · relu(|e| − SETTLE_BAND)]

plus, with `es_smooth_weight` w > 0, w · Σ (a_k − a_(k−1))² Δt on the actions in τ_max (issue 31's
std(Δτ)/τ_max, squared, per second). The ISE alone trades the hold for the swing-up (h2v: 1.005 × the
DP's ISE, but settling 0.81 s and a band of 5.9 mrad); the reward's return instead still cost 8 % of
ISE after 200 generations.
Nothing of ES is stored in the policy: it stays a TD3 actor, saved and played as any.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import torch
from stable_baselines3.common.logger import configure

from analytic import Plant
from mjcyl.lab import SUCCESS_BY
from mjcyl.metrics import SETTLE_BAND
from mjcyl.paper import reported
from mjcyl.tasks import Task
from mjcyl.timing import CONTROL_DT
from mjcyl.vec_env import AnalyticVectorEnv, play

if TYPE_CHECKING:
    from mjcyl.training.callbacks import Checkpoint, EpisodeLog, Evaluation
    from mjcyl.training.config import TrainConfig

HOLD = 0.001  # rad: the hold's hinge: half the goal's 2 mrad band, so the band has room for the latencies
SETTLE_WEIGHT = 100.0  # per rad: outside the settle band after t_s costs 100 × more than inside it
SETTLE_MARGIN = 0.05  # s: the hinges start this much before the paper's settling time, so it is met with room
ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-8  # Adam's defaults (Kingma & Ba), as in Salimans et al.


def objective(theta: np.ndarray, theta_ref: float | np.ndarray, settle_by: float, hold_weight: float) -> np.ndarray:
    """The objective of episodes sampled at the control rate: theta (steps + 1, ...) from the start,
    the angle after each step, toward theta_ref (one, or one per trailing index); one score per
    trailing index (lower better)."""
    e = np.abs(theta - theta_ref)
    t = CONTROL_DT * np.arange(theta.shape[0]).reshape(-1, *([1] * (theta.ndim - 1)))
    late = t >= settle_by - 1e-9
    hinge = hold_weight * np.maximum(e - HOLD, 0.0) + SETTLE_WEIGHT * np.maximum(e - SETTLE_BAND, 0.0)
    return CONTROL_DT * np.sum(e * e + late * hinge, axis=0)


def charged(theta: np.ndarray, lengths: np.ndarray, theta_ref: float | np.ndarray) -> np.ndarray:
    """The angles (steps + 1, n) of episodes of which env i's ended after lengths[i] steps: after an end
    before the last step (the contact broke, or it diverged), the farther from θ_ref (one, or env i's)
    of where it ended and of its start, held, so that breaking the contact never scores better than
    not moving."""
    theta = theta.copy()
    refs = np.broadcast_to(theta_ref, theta.shape[1:])
    for i in np.flatnonzero(lengths < theta.shape[0] - 1):
        k = lengths[i]
        ended, start = theta[k, i], theta[0, i]
        theta[k + 1 :, i] = ended if abs(ended - refs[i]) >= abs(start - refs[i]) else start
    return theta


def roughness(actions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Σ (a_k − a_(k−1))² Δt of each env's first episode: actions (steps, n) in τ_max, as `play` played
    them, of which env i's first episode took lengths[i]. Per second of episode it is the square of the
    goals' std(Δτ)/τ_max (issue 31) where the torque steps have no mean."""
    steps = np.diff(actions, axis=0)
    first = np.arange(1, actions.shape[0])[:, None] < lengths[None, :]
    return CONTROL_DT * np.sum(np.where(first, steps * steps, 0.0), axis=0)


def centred_ranks(scores: np.ndarray) -> np.ndarray:
    """Ranks of `scores` mapped onto [−0.5, 0.5] (the lowest −0.5), ties by order."""
    ranks = np.empty(scores.size)
    ranks[np.argsort(scores, kind="stable")] = np.arange(scores.size)
    return ranks / max(scores.size - 1, 1) - 0.5


class SearchGradient:
    """Antithetic ES with centred ranks and Adam, on a flat parameter vector, minimizing: `ask()` N
    directions ε_i, score the 2N points w + σ ε_i, then w − σ ε_i, and `tell(scores)` to step. With
    `segments`, w is the concatenation of those parts (a matrix shape (rows, columns), or a vector
    length), and each direction is a rank-one u vᵀ on each matrix (u, v standard normal) and Gaussian
    on each vector: the covariance of Gaussian noise (the identity), kept as `factors` (per segment,
    (U, V) or B, one row per direction) so that the policies of a generation can share each layer's
    matrix product. Its state (w, Adam's moments, the step count and the noise generator's) is plain
    arrays and numbers, for checkpoints."""

    def __init__(
        self,
        w: np.ndarray,
        directions: int,
        sigma: float,
        learning_rate: float,
        seed: int,
        segments: list[tuple[int, int] | int] | None = None,
    ) -> None:
        if directions < 1 or not (sigma > 0 and learning_rate > 0):
            raise ValueError(
                f"ES needs directions >= 1, sigma > 0, learning_rate > 0; got {directions, sigma, learning_rate}"
            )
        self.w = np.array(w, dtype=np.float64)
        sizes = [int(np.prod(part)) for part in segments or [self.w.size]]
        if sum(sizes) != self.w.size:
            raise ValueError(f"segments of {sum(sizes)} values for {self.w.size} parameters")
        self.segments = segments or [self.w.size]
        self.directions, self.sigma, self.learning_rate = directions, sigma, learning_rate
        self.m, self.v = np.zeros_like(self.w), np.zeros_like(self.w)
        self.steps = 0
        self.rng = np.random.default_rng(seed)
        self.factors: list = []
        self._eps: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        n, self.factors, parts = self.directions, [], []
        for part in self.segments:
            if isinstance(part, tuple):
                u, v = self.rng.standard_normal((n, part[0])), self.rng.standard_normal((n, part[1]))
                self.factors.append((u, v))
                parts.append((u[:, :, None] * v[:, None, :]).reshape(n, -1))
            else:
                self.factors.append(self.rng.standard_normal((n, part)))
                parts.append(self.factors[-1])
        self._eps = np.concatenate(parts, axis=1)
        return self._eps

    def tell(self, scores: np.ndarray) -> None:
        if self._eps is None or scores.shape != (2 * self.directions,):
            raise ValueError(f"tell() wants the {2 * self.directions} scores of the last ask()")
        r = centred_ranks(scores)
        grad = (r[: self.directions] - r[self.directions :]) @ self._eps / (2 * self.directions * self.sigma)
        (b1, b2), self.steps = ADAM_BETAS, self.steps + 1
        self.m = b1 * self.m + (1 - b1) * grad
        self.v = b2 * self.v + (1 - b2) * grad * grad
        step = (self.m / (1 - b1**self.steps)) / (np.sqrt(self.v / (1 - b2**self.steps)) + ADAM_EPS)
        self.w = self.w - self.learning_rate * step
        self._eps = None

    def state(self) -> dict:
        return {"steps": self.steps, "rng": self.rng.bit_generator.state}

    def arrays(self) -> dict[str, np.ndarray]:
        return {"w": self.w, "m": self.m, "v": self.v}

    def restore(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        self.steps = int(state["steps"])
        self.rng.bit_generator.state = state["rng"]
        self.w, self.m, self.v = (np.array(arrays[k], dtype=np.float64) for k in ("w", "m", "v"))


class ActorEpisodes:
    """Many versions of one TD3 actor (its weights as flat vectors) played at once on the analytic
    backend from the task's start at rest, each on every lag in `lags`: the actor's own input
    features, then its layers sharing each product with the mean's matrix. With `draws` (a config's
    AnalyticVectorEnv arguments that draw each episode: ranges, noise, lags, targets, a history),
    each on the same `scenarios` draws instead, new ones for each `generation`; with targets, the
    hinges start at SUCCESS_BY (the lab set's success), each episode toward its own target."""

    def __init__(
        self,
        model,
        task: Task,
        plant: Plant,
        lags: tuple[int, ...],
        steps: int,
        previous_action: bool = False,
        draws: dict | None = None,
        scenarios: int = 0,
    ) -> None:
        actor = model.policy.actor
        modules = list(actor.mu)
        if not (modules and isinstance(modules[-1], torch.nn.Tanh)):
            raise ValueError("ES plays TD3 actors: layers ending in tanh")
        self.layers = [m for m in modules[:-1] if isinstance(m, torch.nn.Linear)]
        self.activations = [m for m in modules[:-1] if not isinstance(m, torch.nn.Linear)]
        if len(self.activations) != len(self.layers) - 1:
            raise ValueError("ES plays actors of alternating linear layers and activations")
        self.features = actor.features_extractor
        self.task, self.plant, self.lags, self.steps = task, plant, tuple(lags), steps
        self.previous_action = previous_action
        self.spec = task
        self.draws, self.scenarios, self.generation = draws, scenarios, 0
        targets = draws is not None and draws.get("targets") is not None
        self.settle_by = SUCCESS_BY if targets else settle_by(task, plant)
        self.width = scenarios if draws is not None else len(self.lags)  # episodes per policy
        self.refs = np.full(self.width, task.theta_ref)  # each episode's target (the last generation's)
        self.roughness: np.ndarray = np.zeros(self.width)  # each episode's Σ (Δa)² Δt (the last played)

    @property
    def segments(self) -> list[tuple[int, int] | int]:
        """The parts of `weights`, in order: each layer's matrix shape, then its bias's length."""
        return [
            part
            for layer in self.layers
            # cast: torch.Size is typed tuple[int, ...]; a Linear's weight is a matrix (out_features, in_features)
            for part in (cast(tuple[int, int], tuple(layer.weight.shape)), layer.bias.numel())
        ]

    @property
    def weights(self) -> np.ndarray:
        """The actor's weights as one flat vector (each layer's matrix, then its bias)."""
        parts = [p.detach().numpy().ravel() for layer in self.layers for p in (layer.weight, layer.bias)]
        return np.concatenate(parts).astype(np.float64)

    def load(self, w: np.ndarray) -> None:
        """Put flat weights `w` into the actor."""
        with torch.no_grad():
            flat = torch.as_tensor(w[None], dtype=torch.float32)
            for layer, (W, b) in zip(self.layers, self._unflatten(flat), strict=True):
                layer.weight.copy_(W[0])
                layer.bias.copy_(b[0])

    def _unflatten(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        out, i = [], 0
        for layer in self.layers:
            nw, nb = layer.weight.numel(), layer.bias.numel()
            out.append((flat[:, i : i + nw].reshape(-1, *layer.weight.shape), flat[:, i + nw : i + nw + nb]))
            i += nw + nb
        return out

    def play_around(self, w: np.ndarray, factors: list, sigma: float) -> np.ndarray:
        """The angles (steps + 1, 2N + 1, len(lags)) of the episodes of w + σ ε_i, then w − σ ε_i, then
        w, for the directions of SearchGradient's `factors` (with `segments` these): each layer's
        product with w's matrix is shared, and each policy adds its rank-one term."""
        n = factors[0][0].shape[0]
        base = self._unflatten(torch.as_tensor(w[None], dtype=torch.float32))
        sign = torch.tensor([sigma] * n + [-sigma] * n + [0.0], dtype=torch.float32)[:, None, None]

        def pad(a: np.ndarray) -> torch.Tensor:  # the directions, and a zero one for w itself
            return torch.as_tensor(np.concatenate([a, a, np.zeros((1, *a.shape[1:]))]), dtype=torch.float32)

        noise = [(pad(factors[2 * j][0]), pad(factors[2 * j][1]), pad(factors[2 * j + 1])) for j in range(len(base))]

        def layer(j: int, x: torch.Tensor) -> torch.Tensor:
            (W, b), (u, v, beta) = base[j], noise[j]
            rank_one = torch.einsum("pli,pi->pl", x, v).unsqueeze(2) * u.unsqueeze(1)
            return torch.matmul(x, W[0].T) + b[0] + sign * (rank_one + beta.unsqueeze(1))

        return self._episodes(2 * n + 1, layer)

    def _episodes(self, p: int, layer) -> np.ndarray:
        """The angles of p policies, each on every lag (or scenario): `layer(j, x)` the j-th layer's output on
        x (p, width, in)."""
        n = self.width
        episode_steps = self.steps + 1
        if self.draws is None:
            env = AnalyticVectorEnv(
                p * n,
                self.task,
                self.plant,
                action_type="continuous",
                episode_steps=episode_steps,
                latency=max(self.lags),
                previous_action=self.previous_action,
            )
            obs, info = env.reset(seed=0)
            env.lag[:] = np.tile(self.lags, p)
        else:
            drawn, env = (
                AnalyticVectorEnv(k, self.task, self.plant, action_type="continuous", episode_steps=episode_steps,
                                  **self.draws)
                for k in (n, p * n)
            )  # fmt: skip
            drawn.reset(seed=self.generation)  # the generation's n draws
            obs, info = env.reset(seed=self.generation)
            _tile(env, drawn)
            info = {**info, "theta": env.theta.copy()}  # the tiled starts, where play reads the first angles
        obs = env._observation()  # with each env's lag from its first reading on (all readings are the start's)
        self.refs = env.theta_refs[:n].copy()

        actions = []

        def act(obs: np.ndarray) -> np.ndarray:  # in τ_max, as the env takes them
            x = self.features(torch.as_tensor(obs)).reshape(p, n, -1)
            for j in range(len(self.layers)):
                x = layer(j, x)
                x = self.activations[j](x) if j < len(self.activations) else torch.tanh(x)
            actions.append(x.reshape(p * n).numpy().astype(np.float64))
            return actions[-1][:, None]

        with torch.no_grad():
            theta, _, lengths = play(env, obs, info, act, self.steps)
        self.roughness = roughness(np.array(actions), lengths).reshape(p, n)
        return charged(theta, lengths, env.theta_refs).reshape(self.steps + 1, p, n)

    def score(self, angles: np.ndarray, hold_weight: float, smooth_weight: float = 0.0) -> np.ndarray:
        """The objective of each policy of `angles` (as `play_around` gives them), averaged over the lags
        (or scenarios), plus `smooth_weight` × the roughness of the same episodes (the last played)."""
        start = self.settle_by - SETTLE_MARGIN
        return (objective(angles, self.refs, start, hold_weight) + smooth_weight * self.roughness).mean(axis=1)


def _tile(env: AnalyticVectorEnv, drawn: AnalyticVectorEnv) -> None:
    """Every block of `env` started as `drawn`'s envs were (cylinders, starts, targets, lags and noise
    scales) and reading the same noise, so that each policy of a generation meets the same draws."""
    index = np.tile(np.arange(drawn.num_envs), env.num_envs // drawn.num_envs)
    env.noise_period = drawn.num_envs
    env.plants = [drawn.plants[i] for i in index]
    if env.ranges:
        env.plant = Plant.stack(env.plants)
    for name in ("theta", "omega", "theta_refs", "reward_theta0", "lag", "safe", "noise"):
        getattr(env, name)[:] = getattr(drawn, name)[index]
    env._sense(env._all, fill=True)


def settle_by(task: Task, plant: Plant) -> float:
    """s: the paper's RL settling time for this task and cylinder, where ES's hinges start."""
    c = plant.cylinder
    paper = reported("RL", task.name, c.mass, c.a, c.b)
    if paper is None or paper.settling_time is None:
        raise ValueError(
            f"ES's objective starts at the paper's settling time, which it gives for no such {task.name} plant"
        )
    return paper.settling_time


def lags(config: TrainConfig) -> tuple[int, ...]:
    """The sensor lags ES plays each policy on: those the config trains with."""
    return tuple(range(config.latency + 1)) if config.latency_mix else (config.latency,)


def polish(
    model,
    config: TrainConfig,
    task: Task,
    plant: Plant,
    seed: int,
    evaluation: Evaluation,
    keeper: Checkpoint,
    log: EpisodeLog,
    best_path: Path,
    progress: bool,
    resumed: dict | None = None,
    learned: bool = True,
) -> None:
    """ES's phase of a run (module doc): from the actor in `best_path` (or, `resumed`, the state of the
    run's checkpoint inside it, as read_checkpoint gives it; `learned`: TD3's learn() ran in this process
    and set up the callbacks), `config.es_generations` generations at
    most, with an evaluation every `es_eval_every` (the run's `evaluation`: best.zip, eval.csv and the
    stopping rule, which starts its patience afresh) and a checkpoint (no replay buffer) after each.
    `model.num_timesteps` counts ES's env steps too. The model's actor ends as ES's mean."""
    draws = config.env_kwargs() if config.draws else None
    by = SUCCESS_BY if config.targets else settle_by(task, plant)
    steps = round(config.es_horizon * by / CONTROL_DT)
    episodes = ActorEpisodes(
        model, task, plant, lags(config), steps, config.previous_action, draws, config.es_scenarios
    )
    if resumed is None:
        model.set_parameters(str(best_path), exact_match=True, device="cpu")
    es = SearchGradient(
        episodes.weights, config.es_directions, config.es_sigma, config.es_learning_rate, seed, episodes.segments
    )
    if resumed is None:
        evaluation.rule.stopped, evaluation.rule.stale = None, 0  # patience afresh
    if not learned:  # a resumed run goes straight here: the callbacks and the logger learn() would have set up
        tb = getattr(model, "tensorboard_log", None)
        model.set_logger(configure(str(Path(tb) / "es") if tb else None, ["tensorboard"] if tb else []))
        for callback in (evaluation, keeper):
            callback.init_callback(model)
    if resumed is not None:
        with np.load(io.BytesIO(resumed["files"]["es.npz"]), allow_pickle=False) as arrays:  # the bytes signed
            es.restore(resumed["es"], dict(arrays))
    keeper.parts["es"] = es
    evaluation.rule.min_gain = 0.0  # ES lowers the ISE in steps each below fast's 1 %: any new best is a gain
    per_generation = (2 * config.es_directions + 1) * episodes.width * steps
    start, before = time.perf_counter(), log.elapsed
    from tqdm.auto import tqdm

    bar = tqdm(total=config.es_generations, initial=es.steps, unit="gen", desc="ES", disable=not progress)
    try:
        while es.steps < config.es_generations:
            episodes.generation = es.steps  # a generation's draws, the same after a resume
            es.ask()
            angles = episodes.play_around(es.w, es.factors, es.sigma)
            scores = episodes.score(angles, config.es_hold_weight, config.es_smooth_weight)
            es.tell(scores[:-1])
            model.num_timesteps += per_generation
            bar.update(1)
            bar.set_postfix(objective=f"{scores[-1]:.4f}", refresh=False)
            if es.steps % config.es_eval_every and es.steps < config.es_generations:
                continue
            episodes.load(es.w)
            log.elapsed = before + time.perf_counter() - start
            evaluation.num_timesteps = keeper.num_timesteps = model.num_timesteps
            evaluation.record()
            model.logger.dump(model.num_timesteps)  # the evaluation's eval/* values, to TensorBoard
            keeper.save(replay=False)
            if evaluation.rule.stopped is not None:
                break
    finally:
        bar.close()
        log.elapsed = before + time.perf_counter() - start
    episodes.load(es.w)
