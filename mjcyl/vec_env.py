"""N analytic cylinders stepped together in one numpy call: an SB3 VecEnv for fast training.

The same model and rewards as `EllipticCylinderEnv(backend="analytic")` — `Plant.advance` and
`mjcyl.rewards` take arrays — so one step of n envs costs about what one env costs, instead of n
Python round trips. Discrete actions only (DQN's). Unlike the env it does not check the contact
(slip, lift-off), which the default plant never reaches at the speeds training visits.
Optionally, an episode starts anywhere in a region of (θ, ω) instead of at the task's start
("exploring starts"): the agent then sees the whole state space from the first step, not only what
its own ε-greedy play reaches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from analytic import EllipticCylinder, Plant
from mjcyl import rewards
from mjcyl.env import make_plant
from mjcyl.tasks import get_task
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT, EPISODE_STEPS


@dataclass(frozen=True)
class Starts:
    """Where episodes start: with probability `p_task` the task's θ0 at rest, else θ uniform on
    [theta_lo, theta_hi] [rad] and ω uniform on the speeds with energy E(θ, ω) ≤ energy_max [J]: every
    state that matters, and none so fast that it rolls away for whole turns (their huge errors would
    swamp the Q-values of the states that do matter)."""

    theta_lo: float
    theta_hi: float
    energy_max: float
    p_task: float = 0.0

    def sample(self, rng: np.random.Generator, n: int, cylinder: EllipticCylinder) -> tuple[np.ndarray, np.ndarray]:
        """n exploring start states (θ, ω)."""
        theta = rng.uniform(self.theta_lo, self.theta_hi, n)
        kinetic = np.maximum(self.energy_max - cylinder.potential_energy(theta), 0.0)
        omega_max = np.sqrt(2.0 * kinetic / cylinder.inertia(theta))
        return theta, omega_max * rng.uniform(-1.0, 1.0, n)


class AnalyticVecEnv(VecEnv):
    """`n_envs` copies of the analytic env (task, plant, reward as in EllipticCylinderEnv), with
    observations [θ, ω, θ_ref] (float32), actions 0/1/2 → −τ_max/0/+τ_max (with a field: 90° behind
    the magnet, off, 90° ahead), truncation after
    `episode_steps` (reported as SB3's `TimeLimit.truncated`, so the value bootstraps), starts from
    `starts` (None: the task's start at rest), and rewards clipped below at `reward_floor`, then
    multiplied by `reward_scale`."""

    def __init__(
        self,
        n_envs: int,
        task: str = "h2v",
        plant: Plant | None = None,
        reward: str = "normalized",
        episode_steps: int = EPISODE_STEPS,
        starts: Starts | None = None,
        reward_scale: float = 1.0,
        reward_floor: float = -np.inf,
        **parameters,
    ) -> None:
        spec = get_task(task)
        self.plant = make_plant(plant, **parameters)
        if reward not in rewards.REWARDS:
            raise ValueError(f"unknown reward {reward!r}; valid: {sorted(rewards.REWARDS)}")
        if not (isinstance(n_envs, int) and n_envs > 0):
            raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
        self.task, self.theta0, self.theta_ref = task, spec.theta0, spec.theta_ref
        self.cylinder, self.tau_max = self.plant.cylinder, self.plant.tau_max
        self.reward_fn, self.reward_scale, self.reward_floor = (
            rewards.REWARDS[reward],
            float(reward_scale),
            reward_floor,
        )
        self.episode_steps, self.starts = episode_steps, starts
        self.render_mode = None
        big = np.finfo(np.float32).max
        observation_space = gym.spaces.Box(-big, big, shape=(3,), dtype=np.float32)
        super().__init__(n_envs, observation_space, gym.spaces.Discrete(3))
        self.theta = np.full(n_envs, self.theta0)
        self.omega = np.zeros(n_envs)
        self.actuator = tuple(np.zeros(n_envs) for _ in range(self.plant.actuator_size))
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self._rng = np.random.default_rng()
        self._actions = np.ones(n_envs, dtype=np.int64)

    # -- the VecEnv API ----------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None:  # VecEnv.seed() stores seeds for the next reset
            self._rng = np.random.default_rng(self._seeds[0])
        self._reset_seeds()
        self._start(np.arange(self.num_envs))
        return self._observation()

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions).reshape(self.num_envs)
        if not np.all((actions >= 0) & (actions <= 2)):
            raise ValueError(f"invalid actions {actions!r}: expected 0 (-tau_max), 1 (0) or 2 (+tau_max)")
        self._actions = actions.astype(np.int64)

    def step_wait(self):
        level = self._actions - 1
        tau = level * self.tau_max
        command = self.plant.discrete_command(level, self.theta)
        self.theta, self.omega, _, self.actuator = self.plant.advance(
            self.theta, self.omega, 0.0, command, self.actuator, CONTROL_DT, ANALYTIC_SUBSTEPS
        )
        self.steps += 1
        reward, _ = self.reward_fn(self.theta, self.omega, tau, self.theta_ref, self.theta0)
        reward = np.maximum(reward, self.reward_floor)
        obs = self._observation()
        done = self.steps >= self.episode_steps
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(done)
        for i in ended:  # never terminated: every end is a time limit, so SB3 bootstraps from it
            infos[i] = {"terminal_observation": obs[i].copy(), "TimeLimit.truncated": True}
        if ended.size:
            self._start(ended)
            obs = self._observation()
        return obs, (self.reward_scale * reward).astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Attributes are shared by all envs (one numpy state): set for all of them, or refuse."""
        if len(list(self._get_indices(indices))) != self.num_envs:
            raise NotImplementedError(
                f"AnalyticVecEnv's {attr_name!r} is shared by all its envs; set it with indices=None"
            )
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise NotImplementedError("AnalyticVecEnv steps its envs together; it has no per-env methods")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    # -- helpers -----------------------------------------------------------------------------
    def _start(self, index: np.ndarray) -> None:
        self.steps[index] = 0
        self.theta[index], self.omega[index] = self.theta0, 0.0
        for q in self.actuator:
            q[index] = 0.0
        s = self.starts
        if s is None:
            return
        explore = index[self._rng.random(index.size) >= s.p_task]
        self.theta[explore], self.omega[explore] = s.sample(self._rng, explore.size, self.cylinder)

    def _observation(self) -> np.ndarray:
        return np.stack([self.theta, self.omega, np.full(self.num_envs, self.theta_ref)], axis=1).astype(np.float32)
