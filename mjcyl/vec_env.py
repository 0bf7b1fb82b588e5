"""N analytic cylinders stepped together in one numpy call: a Gymnasium vector env, and SB3's VecEnv
over it for training.

The same model and rewards as `EllipticCylinderEnv(backend="analytic")` — `Plant.advance` and
`mjcyl.rewards` take arrays — so one step of n envs costs about what one env costs, instead of n
Python round trips. Each env may have its own cylinder (plant values drawn at each of its episode
starts), and a sensor (noise, latency) like `mjcyl.wrappers`, all from the vector env's seeded
generator. Its episodes end as the env's do (the contact checked as the analytic backend checks it),
and its step and info are those Gymnasium's SyncVectorEnv (autoreset mode SAME_STEP) gives over the
env, key for key.

`AnalyticVectorEnv` is what the env's Gymnasium `vector_entry_point` (mjcyl.vectors.vector_env) gives
where no backend is named:
`gym.make_vec("mjcyl/EllipticCylinder-v0", num_envs=N, vectorization_mode="vector_entry_point")`.
Its physics is three methods (`_advance`, `_nonfinite`, `_substep_contact`) and its info one
(`_state_info`): mjcyl.vec_mujoco replaces those with MuJoCo on threads.
`AnalyticVecEnv` is the same envs as an SB3 VecEnv; it imports SB3 (and torch) on first use only,
so the vector env itself builds without them.
Optionally, an episode starts anywhere in a region of (θ, ω) instead of at the task's start
("exploring starts"): the agent then sees the whole state space from the first step, not only what
its own ε-greedy play reaches.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from analytic import EllipticCylinder, Plant
from analytic.plant import safe_speeds
from mjcyl import rewards
from mjcyl.backends import contact_labels
from mjcyl.env import (
    ACTION_TYPES,
    ACTION_UNITS,
    OMEGA_LIMIT,
    action_scale,
    action_space,
    check_floor,
    contact_charge,
    make_plant,
)
from mjcyl.lab import RandomTargets
from mjcyl.tasks import Task, get_task
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT, EPISODE_STEPS, MAX_HISTORY
from mjcyl.wrappers import check_ranges

REWARD_SPAN = 0.5 * math.pi  # rad: with random targets, the rewards' angle term is in units of h2v's distance
# measured: the bench pilot, trained on U(0, 1) x the noise, held the nominal upright 20.7 mrad off (torque
# -0.057 mN m, just outside the 20 mrad band) with a perfect sensor, and within it with the lab's noise
NOISE_FREE = 0.2  # with noise_mix, the share of episodes on a perfect sensor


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
        """n exploring start states (θ, ω) (`cylinder` one, or a batch of n)."""
        theta = rng.uniform(self.theta_lo, self.theta_hi, n)
        kinetic = np.maximum(self.energy_max - cylinder.potential_energy(theta), 0.0)
        omega_max = np.sqrt(2.0 * kinetic / cylinder.inertia(theta))
        return theta, omega_max * rng.uniform(-1.0, 1.0, n)


class AnalyticVectorEnv(VectorEnv):
    """`num_envs` analytic envs in one numpy state (a Gymnasium `VectorEnv`).

    Observations [θ, θ̇, θ_ref] (float32) as the sensor gives them, with `previous_action` a fourth:
    the torque the last action asked for, in τ_max (−1/0/+1 for discrete; 0 at a start); with
    `history` H, [θ_ref, the last H angle readings newest first, the last H such torques last first]
    (mjcyl.control.features.BenchInputs; a start fills the readings with its first); actions as the env's
    (`action_type` "discrete": 0/1/2 → −τ_max/0/+τ_max, with a field 90° behind the magnet, off, 90°
    ahead; "continuous": a torque in units of each env's own τ_max, saturated at ±1, or with a field its
    angle ψ in units of π; with `action_units="si"` in N m or rad).
    Rewards as the env's with its `reward_floor` (and its charge where the contact breaks), then
    multiplied by `reward_scale`. Episodes end as the env's: truncated after `episode_steps` or where
    the state diverges, terminated where the contact breaks. An ended env starts again in the same
    step, as Gymnasium's SyncVectorEnv does in autoreset mode SAME_STEP: `info["final_obs"]` (an object
    array) and `info["final_info"]` hold the ended envs' last observation and info, masked by
    `_final_obs` and `_final_info`, and the top-level info holds their new episode's first, as a reset
    gives it (no reward terms: their masks are False there).
    `info` holds the env's keys (the true state, not the sensor's), an array each, with its `_key` mask.

    Each env's episode runs on `plant` (or the env's values by name) with the values in `ranges`
    ({name: (low, high)}, SI) drawn uniformly at its start; the sensor adds N(0, σ²) noise to θ and θ̇
    (`sensor_noise` = (σθ rad, σω rad/s)) and gives the reading of `latency` control steps ago (the
    first held until then), as the wrappers SensorNoise and Latency do; with `latency_mix`, each env's
    lag is drawn uniformly from 0…`latency` steps at its episode's start, and with `noise_mix` its
    noise's σ is 0 (a perfect sensor) in NOISE_FREE of the episodes and U(0, 1) × `sensor_noise` in the
    others. Starts: `starts` (None: the task's start at rest), or with
    `targets` (an `mjcyl.lab.RandomTargets`) each episode's start and target drawn as that set's are
    (the observation's θ_ref is each env's; the rewards' angle term is then in units of REWARD_SPAN, a
    quarter turn, whatever the target's distance).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012
    backend_name = "analytic"
    contact_keys: tuple[str, ...] = ("tau_applied", "normal_force", "friction_force", "contact")  # none once diverged

    def __init__(
        self,
        num_envs: int,
        task: str | Task = "h2v",
        plant: Plant | None = None,
        reward: str = "normalized",
        action_type: str = "discrete",
        action_units: str = "normalized",
        episode_steps: int = EPISODE_STEPS,
        starts: Starts | None = None,
        reward_scale: float = 1.0,
        reward_floor: float = -math.inf,
        ranges: dict[str, tuple[float, float]] | None = None,
        sensor_noise: tuple[float, float] = (0.0, 0.0),
        latency: int = 0,
        previous_action: bool = False,
        latency_mix: bool = False,
        targets: RandomTargets | None = None,
        history: int = 0,
        noise_mix: bool = False,
        backend: str = "analytic",
        **parameters,
    ) -> None:
        if backend != self.backend_name:
            raise ValueError(
                f"{type(self).__name__} steps the {self.backend_name} backend, got backend={backend!r}; "
                "mjcyl.vectors.vector_env (the env's vector entry point) builds each"
            )
        if not (isinstance(num_envs, int) and num_envs > 0):
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        if reward not in rewards.REWARDS:
            raise ValueError(f"unknown reward {reward!r}; valid: {sorted(rewards.REWARDS)}")
        if action_type not in ACTION_TYPES:
            raise ValueError(f"unknown action_type {action_type!r}; valid: {list(ACTION_TYPES)}")
        if action_units not in ACTION_UNITS:
            raise ValueError(f"unknown action_units {action_units!r}; valid: {list(ACTION_UNITS)}")
        if not (isinstance(latency, int) and latency >= 0):
            raise ValueError(f"latency must be an int >= 0 (control steps), got {latency!r}")
        if latency_mix and latency < 1:
            raise ValueError("latency_mix draws each episode's lag from 0…latency: give latency >= 1 too")
        if len(sensor_noise) != 2 or not all(math.isfinite(s) and s >= 0 for s in sensor_noise):
            raise ValueError(f"sensor_noise must be (sigma_theta, sigma_omega), finite and >= 0, got {sensor_noise!r}")
        if history and (previous_action or not (isinstance(history, int) and 2 <= history <= MAX_HISTORY)):
            raise ValueError(f"history: 0 (off) or 2 to {MAX_HISTORY} readings, which carry the commands too")
        if targets is not None and starts is not None:
            raise ValueError("targets draw each episode's start with its target: give starts or targets, not both")
        spec = get_task(task)
        self.base_plant = make_plant(plant, **parameters)
        self.ranges = check_ranges(ranges or {}, self.base_plant)
        self.num_envs, self.task, self.action_type = num_envs, spec.name, action_type
        self.action_units = action_units
        self.theta0, self.theta_ref = spec.theta0, spec.theta_ref
        self.reward_fn, self.reward_scale = rewards.REWARDS[reward], float(reward_scale)
        self.reward_floor = check_floor(reward_floor)
        self.episode_steps, self.starts, self.targets = episode_steps, starts, targets
        # each env's episode: its target, and the θ0 its reward's angle term is scaled by (the task's, or
        # with targets a quarter turn short of each target: the same units whatever the target's distance)
        self.theta_refs = np.full(num_envs, spec.theta_ref)
        self.reward_theta0 = np.full(num_envs, spec.theta0)
        self.sigma, self.latency = np.array(sensor_noise, dtype=float), latency
        self.previous_action = bool(previous_action)
        self.latency_mix = bool(latency_mix)
        self.noise_mix = bool(noise_mix)
        self.noise = np.ones((num_envs, 1))  # each env's share of sensor_noise this episode (noise_mix)
        # > 0: the sensor's noise repeats every this many envs (ES's policies each on the same draws)
        self.noise_period = 0
        self.lag = np.full(num_envs, latency)  # each env's latency this episode

        big = np.finfo(np.float32).max
        self.history = history
        size = 1 + 2 * history if history else 4 if self.previous_action else 3
        self.single_observation_space = gym.spaces.Box(-big, big, shape=(size,), dtype=np.float32)
        self.single_action_space = action_space(action_type, action_units, self.base_plant)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None

        self.plants = [self.base_plant] * num_envs  # each env's plant this episode
        self.plant = self.base_plant  # them as one (a Plant.stack batch where they differ)
        self.safe = np.full(num_envs, self.base_plant.safe_speed)  # each env's, as the analytic backend's
        self.theta = np.full(num_envs, self.theta0)
        self.omega = np.zeros(num_envs)
        self.x, self.time = np.zeros(num_envs), np.zeros(num_envs)
        self.actuator = tuple(np.zeros(num_envs) for _ in range(self.base_plant.actuator_size))
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.last_command = np.zeros(num_envs)  # the last action's torque in τ_max (previous_action)
        self._readings = np.zeros((latency + max(history, 1), num_envs, 2))  # the sensor's, oldest first
        self._commands = np.zeros((max(history, 1), num_envs))  # the last actions' torques in τ_max, oldest first
        self._all = np.arange(num_envs)  # every env's index, for the calls that act on them all
        self._obs = self._observation()  # the last one returned: a diverged env's again, as the env does

    # -- the VectorEnv API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"AnalyticVectorEnv.reset takes no options, got {sorted(options)}")
        self._start(self._all)
        self._obs = self._observation()
        info = self._state_info(np.zeros(self.num_envs))
        return self._obs.copy(), _with_masks(info, np.ones(self.num_envs, dtype=bool))

    def step(self, actions):
        command, tau = self._command(actions)
        self.last_command = tau / self.plant.tau_max
        self._commands[:-1] = self._commands[1:]
        self._commands[-1] = self.last_command
        start = self._advance(command)
        self.steps += 1
        with np.errstate(all="ignore"):  # a diverged env's numbers are masked out below
            reward, terms = self.reward_fn(self.theta, self.omega, tau, self.theta_refs, self.reward_theta0)
            info = self._state_info(tau.copy())
            info["contact"] = self._substep_contact(info["contact"], start, command)
        nonfinite = self._nonfinite()
        diverged = nonfinite | (np.abs(self.omega) > OMEGA_LIMIT)
        terminated = (info["contact"] != "rolling") & ~diverged
        truncated = (self.steps >= self.episode_steps) | diverged
        reward = np.where(nonfinite, 0.0, np.maximum(reward, self.reward_floor))
        info.update(terms)
        info["reward_charge"] = self._charge(terminated, terms)
        reward = self.reward_scale * (reward + info["reward_charge"])
        info = _with_masks(info, np.ones(self.num_envs, dtype=bool))
        if diverged.any():
            info["diverged"] = diverged
            _mask(info, self.contact_keys, ~diverged)
            _mask(info, (*terms, "reward_charge"), ~nonfinite)
        self._sense(self._all, fill=False)
        obs = self._observation()
        obs[nonfinite] = self._obs[nonfinite]  # the last good observation, as the env gives
        ended = terminated | truncated
        if ended.any():
            obs, info = self._autoreset(np.flatnonzero(ended), obs, info)
        self._obs = obs
        return obs.copy(), reward, terminated, truncated, info

    # -- the physics: what another backend's vector env replaces ------------------------------
    def _advance(self, command: tuple) -> tuple:
        """Every env one control step on with `command` held; returns what _substep_contact reads, here
        the state it started from."""
        start = (self.theta, self.omega, self.x, self.actuator)
        theta, omega, x, self.actuator = self.plant.advance(
            *start[:3], command, start[3], CONTROL_DT, ANALYTIC_SUBSTEPS
        )
        self.theta, self.omega, self.x = np.asarray(theta), np.asarray(omega), np.asarray(x)  # arrays in, arrays out
        self.time = self.time + CONTROL_DT
        return start

    def _nonfinite(self) -> np.ndarray:
        """Where the state is no number: those envs' step gives their last observation, and no reward."""
        return ~(np.isfinite(self.theta) & np.isfinite(self.omega) & np.isfinite(self.x))

    # -- helpers -----------------------------------------------------------------------------
    def _command(self, actions) -> tuple[tuple, np.ndarray]:
        """The actuator's command for each env, and the torque asked for [N m]: saturation is here."""
        plant = self.plant
        if self.action_type == "discrete":
            actions = np.asarray(actions).reshape(self.num_envs)
            if not np.all((actions >= 0) & (actions <= 2) & (actions == np.round(actions))):
                raise ValueError(f"invalid actions {actions!r}: expected 0 (-tau_max), 1 (0) or 2 (+tau_max)")
            level = actions.astype(np.int64) - 1
            return plant.discrete_command(level, self.theta), level * plant.tau_max
        value = np.asarray(actions, dtype=np.float64).reshape(-1)
        if value.shape != (self.num_envs,) or not np.all(np.isfinite(value)):
            raise ValueError(f"invalid actions {actions!r}: expected {self.num_envs} finite values")
        value = value * action_scale(self.action_units, plant)  # each env's own τ_max
        if plant.actuation == "field":
            psi = np.clip(value, -math.pi, math.pi)
            return plant.field_toward(psi), plant.tau_max * np.sin(psi - self.theta - plant.magnet_angle)
        tau = np.clip(value, -plant.tau_max, plant.tau_max)
        return (tau,), tau

    def _state_info(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        """The env's info of every env's state now (the contact as read at the end of the step)."""
        plant = self.plant
        normal, friction = (np.asarray(f) for f in plant.contact_forces(self.theta, self.omega, self.actuator))
        return {
            "theta": self.theta.copy(),
            "omega": self.omega.copy(),
            "tau": tau,
            "x": self.x.copy(),
            "z": np.asarray(plant.cylinder.center_height(self.theta)),
            "time": self.time.copy(),
            "diverged": np.zeros(self.num_envs, dtype=bool),
            "tau_applied": np.array(plant.applied_torque(self.theta, self.actuator), dtype=float),
            "normal_force": normal,
            "friction_force": friction,
            "contact": contact_labels(plant, normal, friction),
        }

    def _substep_contact(self, contact: np.ndarray, start: tuple, command: tuple) -> np.ndarray:
        """The analytic backend's check within the step, for the envs past their safe speed: the
        step again one substep at a time (for the labels only), the first that is not rolling wins."""
        fast = np.flatnonzero(np.maximum(np.abs(start[1]), np.abs(self.omega)) >= self.safe)
        if not fast.size:
            return contact
        every = (self.num_envs,)
        sub = self.plant.take(fast)
        theta, omega, x = (v[fast] for v in start[:3])
        actuator = tuple(np.broadcast_to(q, every)[fast] for q in start[3])
        held = tuple(np.broadcast_to(c, every)[fast] for c in command)
        found = np.zeros(fast.size, dtype=bool)
        for _ in range(ANALYTIC_SUBSTEPS):
            theta, omega, x, actuator = sub.advance(theta, omega, x, held, actuator, CONTROL_DT / ANALYTIC_SUBSTEPS, 1)
            normal, friction = (np.asarray(f) for f in sub.contact_forces(theta, omega, actuator))
            label = contact_labels(sub, normal, friction)
            new = ~found & (label != "rolling")
            contact[fast[new]] = label[new]
            found |= new
        return contact

    def _charge(self, broken: np.ndarray, terms: dict) -> np.ndarray:
        """The env's charge for a broken contact (0 elsewhere), in its reward units."""
        if not broken.any():
            return np.zeros(self.num_envs)
        penalty = terms["reward_angle"] + terms["reward_velocity"] + terms["reward_torque"]
        charge = contact_charge(
            self.reward_fn,
            self.theta_refs,
            self.reward_theta0,
            self.reward_floor,
            self.episode_steps,
            penalty,
            self.steps,
            self.plant.tau_max,
        )
        return np.where(broken, charge, 0.0)

    def _autoreset(self, index: np.ndarray, obs: np.ndarray, info: dict) -> tuple[np.ndarray, dict]:
        """Start the envs at `index` again, as Gymnasium's SAME_STEP autoreset: their last observation
        and info into final_obs and final_info, their new episode's first into obs and info."""
        ended = np.zeros(self.num_envs, dtype=bool)
        ended[index] = True
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in index:
            final_obs[i] = obs[i]
        final_info = {}
        for key in [k for k in info if not k.startswith("_")]:
            mask = info[f"_{key}"] & ended
            if mask.any():
                final_info[key], final_info[f"_{key}"] = np.where(mask, info[key], _blank(info[key])), mask
        self._start(index)
        fresh = self._state_info(np.zeros(self.num_envs))
        for key in [k for k in info if not k.startswith("_")]:
            info[key][index] = fresh[key][index] if key in fresh else _blank(info[key])[index]
            info[f"_{key}"][index] = key in fresh
            if not info[f"_{key}"].any():  # Gymnasium's vector info has a key only where some env has it
                del info[key], info[f"_{key}"]
        info.update(final_obs=final_obs, _final_obs=ended, final_info=final_info, _final_info=ended.copy())
        return self._observation(), info

    def _start(self, index: np.ndarray) -> None:
        rng = self.np_random
        if self.ranges:
            drawn = {name: rng.uniform(low, high, index.size) for name, (low, high) in self.ranges.items()}
            for j, i in enumerate(index):
                self.plants[i] = self.base_plant.replace(**{name: float(v[j]) for name, v in drawn.items()})
            self.plant = Plant.stack(self.plants)
            self.safe[index] = safe_speeds(self.plant.take(index))
        self.steps[index] = 0
        self.last_command[index] = 0.0
        self._commands[:, index] = 0.0
        self.theta[index], self.omega[index] = self.theta0, 0.0
        if self.targets is not None:
            self.theta[index], self.omega[index], self.theta_refs[index] = self.targets.draw(rng, index.size)
            self.reward_theta0[index] = self.theta_refs[index] - REWARD_SPAN
        self.x[index], self.time[index] = 0.0, 0.0
        self.actuator = tuple(np.array(q, dtype=float) for q in self.actuator)  # advance may give read-only views
        for q in self.actuator:
            q[index] = 0.0
        s = self.starts
        if s is not None:
            explore = index[rng.random(index.size) >= s.p_task]
            self.theta[explore], self.omega[explore] = s.sample(rng, explore.size, self.plant.take(explore).cylinder)
        if self.latency_mix:
            self.lag[index] = rng.integers(0, self.latency + 1, index.size)
        if self.noise_mix:  # U(−NOISE_FREE / (1 − NOISE_FREE), 1) clipped at 0: that share reads a perfect sensor
            low = -NOISE_FREE / (1.0 - NOISE_FREE)
            self.noise[index, 0] = np.maximum(rng.uniform(low, 1.0, index.size), 0.0)
        self._sense(index, fill=True)

    def _sense(self, index: np.ndarray, fill: bool) -> None:
        """The sensor reads the envs at `index`: fill their history with it (a start), or push it."""
        reading = np.stack([self.theta[index], self.omega[index]], axis=1)
        if self.sigma.any():
            if self.noise_period:
                draws = self.np_random.normal(0.0, 1.0, (self.noise_period, 2))[index % self.noise_period]
            else:
                draws = self.np_random.normal(0.0, 1.0, reading.shape)
            reading += draws * self.sigma * self.noise[index]
        if fill:
            self._readings[:, index] = reading
        else:  # every env at once
            self._readings[:-1] = self._readings[1:]
            self._readings[-1] = reading

    def _observation(self) -> np.ndarray:
        newest = len(self._readings) - 1 - self.lag  # each env's reading, lag steps ago
        if self.history:  # θ_ref, the angle readings newest first, the commands last first (BenchInputs)
            angles = self._readings[newest - np.arange(self.history)[:, None], self._all, 0]
            return np.concatenate([self.theta_refs[None], angles, self._commands[::-1]]).T.astype(np.float32)
        seen = self._readings[newest, self._all]
        columns = [seen[:, 0], seen[:, 1], self.theta_refs.copy()]
        if self.previous_action:  # with latency the reading lags the action: (reading, last action) is Markov again
            columns.append(self.last_command)
        return np.stack(columns, axis=1).astype(np.float32)


def play(
    env: AnalyticVectorEnv, obs: np.ndarray, info: dict, act: Callable[[np.ndarray], np.ndarray], steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`steps` steps of `env` from `obs` and `info` (a reset's) with the actions `act(obs)`: every
    env's true θ (steps + 1, n) and torque asked for (steps, n), read from final_info where an
    episode ended, and the steps each env's first episode took (`steps` where it ran to the end, fewer
    where its contact broke or it diverged: the rows after that belong to its next episode)."""
    theta, tau = [info["theta"]], []
    lengths = np.full(env.num_envs, steps)
    for k in range(steps):
        obs, _, terminated, truncated, info = env.step(act(obs))
        final = info.get("_final_info", np.zeros(env.num_envs, dtype=bool))
        last = info.get("final_info", {})
        theta.append(np.where(final, last.get("theta", 0.0), info["theta"]))
        tau.append(np.where(final, last.get("tau", 0.0), info["tau"]))
        first_end = (terminated | truncated) & (lengths == steps)
        lengths[first_end] = k + 1
    return np.array(theta, dtype=float), np.array(tau, dtype=float), lengths


def _with_masks(info: dict[str, np.ndarray], present: np.ndarray) -> dict[str, np.ndarray]:
    """Gymnasium's vector info: each key's array with its `_key` mask (a fresh copy of `present` each)."""
    out = {}
    for key, value in info.items():
        out[key], out[f"_{key}"] = value, present.copy()
    return out


def _mask(info: dict, keys, present: np.ndarray) -> None:
    """Mask `keys` out where not `present`: the env's info has no such key there."""
    for key in keys:
        info[key] = np.where(present, info[key], _blank(info[key]))
        info[f"_{key}"] &= present


def _blank(value: np.ndarray) -> np.ndarray:
    """What Gymnasium's vector info holds where an env has no such key: None, or zero."""
    return np.full(value.shape, None, dtype=object) if value.dtype == object else np.zeros_like(value)


def __getattr__(name: str):
    """`AnalyticVecEnv`, made on first use: only the SB3 adapter needs SB3 (and torch, which it imports)."""
    if name != "AnalyticVecEnv":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = adapter = _sb3_adapter()
    return adapter


def _sb3_adapter() -> type:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class AnalyticVecEnv(VecEnv):
        """`AnalyticVectorEnv` as an SB3 VecEnv, for training: the same arguments (`n_envs` envs), SB3's
        contract (an ended env's last observation in `terminal_observation`, and `TimeLimit.truncated` at
        a time limit, so the value bootstraps from it there), and `seed()` before `reset()`."""

        vector_class: type[AnalyticVectorEnv] = AnalyticVectorEnv  # mjcyl.vec_mujoco's adapter: its MuJoCo one

        def __init__(self, n_envs: int, task: str | Task = "h2v", plant: Plant | None = None, **kwargs) -> None:
            if not (isinstance(n_envs, int) and n_envs > 0):
                raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
            self.env = self.vector_class(n_envs, task, plant, **kwargs)
            super().__init__(n_envs, self.env.single_observation_space, self.env.single_action_space)
            self.render_mode = None
            self._actions: np.ndarray | None = None

        def reset(self) -> np.ndarray:
            obs, _ = self.env.reset(seed=self._seeds[0])  # VecEnv.seed() stores seeds for the next reset
            self._reset_seeds()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self):
            obs, reward, terminated, truncated, info = self.env.step(self._actions)
            done = terminated | truncated
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(done):  # a time limit bootstraps; a broken contact (terminated) does not
                limit = bool(truncated[i] and not terminated[i])
                infos[i] = {"terminal_observation": info["final_obs"][i], "TimeLimit.truncated": limit}
            return obs, reward.astype(np.float32), done, infos

        def close(self) -> None:
            self.env.close()

        def get_attr(self, attr_name: str, indices=None) -> list[Any]:
            return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
            """Attributes are shared by all envs (one numpy state): set for all of them, or refuse."""
            if len(list(self._get_indices(indices))) != self.num_envs:
                raise NotImplementedError(
                    f"AnalyticVecEnv's {attr_name!r} is shared by all its envs; set it with indices=None"
                )
            setattr(self.env, attr_name, value)

        def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
            raise NotImplementedError("AnalyticVecEnv steps its envs together; it has no per-env methods")

        def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

        def get_images(self) -> Sequence[np.ndarray | None]:
            return [None for _ in range(self.num_envs)]

    AnalyticVecEnv.__module__, AnalyticVecEnv.__qualname__ = __name__, "AnalyticVecEnv"  # pickled by name
    return AnalyticVecEnv
