"""The Gymnasium environment over both backends."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import gymnasium as gym
import numpy as np

from analytic import Plant
from analytic.cylinder import Bound
from mjcyl import rewards
from mjcyl.backends import AnalyticBackend, MujocoBackend
from mjcyl.disturbance import Disturbance
from mjcyl.rewards import ArrayLike
from mjcyl.tasks import Task, get_task
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT, EPISODE_STEPS

OMEGA_LIMIT = 1e3  # rad/s: far beyond anything ±1e-3 N m can reach here; past it we call the state diverged
# Starts and targets. θ is unwrapped and observed as float32, whose spacing at 16 turns (7.6e-6 rad) is still
# fine beside the 1 mrad hold band; a start past OMEGA_LIMIT would be one the env calls diverged.
ANGLE = Bound(-32 * math.pi, 32 * math.pi, "rad", "16 turns either way, which a float32 observation still resolves")
SPEED = Bound(-OMEGA_LIMIT, OMEGA_LIMIT, "rad/s", "past it the env calls the state diverged")
BACKENDS = ("mujoco", "analytic")
ACTION_TYPES = ("discrete", "continuous")
ACTION_UNITS = ("normalized", "si")  # a continuous action in units of its limit (τ_max, or π for a field), or SI


class EllipticCylinderEnv(gym.Env):
    """An elliptical cylinder rolling on a plane under a torque limited to ±τ_max.

    ## Description
    The system of Marczewski et al., "Reinforcement Learning for Elliptical Cylinder Motion
    Control Tasks": a solid elliptical cylinder (mass m, semi-axes a ≥ b) rolls without slip on a
    level plane, driven by a torque about its axis. With τ_max = 1e-3 N m the torque cannot lift
    the default cylinder (m 20 g, a 34 mm, b 26 mm) over its potential barrier directly: it must
    swing. Two backends simulate it: `"analytic"` integrates the Linden equation
    J(θ) θ̈ = τ − τ_p(θ) − τ_f(θ, θ̇) (RK4, 1 ms substeps); `"mujoco"` steps an ellipsoid–plane
    contact model (models/ellipse.xml). θ = 0 rests on the semi-minor axis (stable), θ = π/2
    stands on the semi-major axis (unstable); positive torque increases θ and rolls towards +x.

    ## Action Space
    `action_type="discrete"` (the paper's): `Discrete(3)`, 0 → −τ_max, 1 → 0, 2 → +τ_max.
    `action_type="continuous"`: `Box([-1], [1])`, a torque in units of the episode's τ_max (the scale
    SB3's and RL Zoo's algorithms assume), saturated at ±1; `action_units="si"`: `Box([-τ_max], [τ_max])`
    in N m instead.
    The command is held for one control step of 10 ms (ten 1 ms physics steps on the analytic
    backend; MuJoCo's timestep is set in the model). With `actuation="field"` the actions place a
    uniform field of full strength: discrete 0 / 2 put it 90° behind / ahead of the magnet as
    measured at the start of the step (−τ_max / +τ_max then, falling off as the cylinder turns) and
    1 switches it off; continuous actions are the field's angle ψ: in units of π in `Box([-1], [1])`,
    or with `action_units="si"` in rad, `Box([-π], [π])`.

    ## Observation Space
    `Box(-3.4e38, 3.4e38, (3,), float32)` (unbounded in effect):
    [θ (rad, unwrapped: not wrapped to ±π), θ̇ (rad/s), θ_ref (rad)].

    ## Rewards
    `reward="normalized"` (paper eq. 2): 2 if |θ − θ_ref| < 0.001 and |θ̇| < 0.001; 1 if
    |θ − θ_ref| < 0.02; else −[(π (θ − θ_ref)/(θ_ref − θ0))² + 0.025 θ̇² + 4000 τ²], with θ0
    the task's start angle. `reward="basic"` (eq. 1): 2 if |e| < 0.01 and |θ̇| < 1; 1 if |e| < 0.05;
    else −(e² + 0.1 θ̇² + 0.001 τ²). `reward="graded"`: eq. 2, but 2 − |e|/0.02 for |e| < 0.02 at
    any speed (a hold that pays more the closer it is). `reward="ise"`: eq. 2's angle term alone,
    everywhere. `reward_floor` (default −inf: none) raises every step's reward to at least it.
    Each reward is at most its value at the target at rest (2; "ise": 0), and unbounded below (θ is
    unwrapped, and θ̇ is free) unless `reward_floor` bounds it.
    The step that breaks the contact (Episode End) adds `reward_charge` = n · r_worst − k · r_best
    (k: the steps taken, n: `episode_steps`), so that the return of a cut episode is n · r_worst less
    how far each of its steps fell short of the best: below every full episode's, whose steps each
    earn at least r_worst. (Charging only the n − k steps left would not do that, and near the time
    limit would charge next to nothing where training bootstraps past it: n · r_worst is below the
    discounted worst future r_worst / (1 − γ) for γ ≤ 1 − 1/n.) r_worst is
    `reward_floor` where it is finite (exactly the least reward then); without a floor, no reward
    has a least value, and r_worst is the lesser of that step's penalty (the "otherwise" branch:
    the broken state held) and the penalty of standing at θ0 under full torque (so a cut episode
    never beats one that never moves).
    `info` holds each term: reward_bonus, reward_angle, reward_velocity, reward_torque, reward_charge.

    ## Starting State
    The task's θ0 at rest (`v2v`: π/2 → 3π/2, `h2v`: 0 → π/2, `h2h`: 0 → π, `v2h`: π/2 → π), the
    arguments theta0 and omega0 where given, or `reset(options={"theta0": ..., "omega0": ...})`
    (|θ0| ≤ 32π rad, |θ̇0| ≤ 1000 rad/s). Deterministic: the seed does not move it.
    `reset(options={"parameters": {"mass": ..., "viscous": ..., ...}})` runs the episode on the
    env's plant with those values replaced (any of the plant's but `actuation`; a reset without
    them goes back to the env's plant). The action space stays the env's: a continuous torque is
    saturated at the episode's τ_max, and a discrete action gives ±its τ_max. MuJoCo recompiles its
    model then (about 3 ms: `python scripts/bench_env.py`), the analytic backend just swaps the plant.

    ## Episode End
    Truncated after `episode_steps` (2048 = 20.48 s). A non-finite state or observation, or
    |θ̇| > 1000 rad/s, truncates at once with `info["diverged"] = True`; reset before stepping on.
    Terminated (a failure: there is no state after it to value) at the step where the contact
    breaks, on both backends: `info["contact"]` says how, "airborne" or "slipping", and the step's
    reward carries the charge of Rewards. The analytic backend describes rolling only, and calls
    the contact broken where, at the end of the step or (fast, past the plant's safe speed) at any
    1 ms substep, the normal force would be negative ("airborne") or the friction force beyond μ N
    ("slipping"); MuJoCo, where its center rises 10 µm off the plane or its contact point slides
    5 µm within a step (plus the creep rolling resistance brings) or its friction is at the cone's
    edge (mjcyl.backends). Reset before stepping on.

    ## Info
    theta, omega (float64), tau (N m commanded; with a field, its torque at the start of the step),
    tau_applied (N m, the actuator's torque at the end of the step: differs with lag, a slew limit,
    a field or a disturbance),
    x, z (center in m: x the horizontal travel since reset, z the height above the plane), time (s),
    normal_force and friction_force (N, the plane's force on the cylinder, friction along +x),
    contact ("rolling" | "slipping" | "airborne"), diverged, the reward terms (reward_charge: 0 but
    where the contact broke), and for MuJoCo
    `penetration` (m) and `slip` (m: x minus the rolled distance ∫h dθ since reset).

    ## Arguments
    task ("v2v" | "h2v" | "h2h" | "v2h"), backend ("mujoco" | "analytic"), plant (an
    `analytic.Plant`; default the paper's ideal cylinder), or any of its values by name, which
    replace the plant's: mass (kg), a, b (m), tau_max (N m), viscous (N m s/rad), rolling_resistance
    (m), friction (μ), actuator_lag (s), tau_rate_max (N m/s: the torque's slew limit, 0 none),
    actuation ("torque" | "field"), magnet_angle (rad); reward
    ("normalized" | "graded" | "basic" | "ise"), action_type ("discrete" | "continuous"), action_units
    ("normalized" | "si"), render_mode (None | "rgb_array": render() returns the picture of
    mjcyl.render), theta0 and theta_ref (rad, |·| ≤ 32π) and omega0 (rad/s, the start's speed),
    which override the task's, episode_steps (2048),
    disturbance (an `mjcyl.disturbance.Disturbance`: the actuator's response factor, torque noise and
    pulses, drawn at each reset from the env's generator; a torque actuator only),
    reward_floor (−inf), width and height (pixels of the picture, 640 x 480).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": round(1 / CONTROL_DT)}  # noqa: RUF012 (Env's)

    def __init__(
        self,
        task: str | Task = "h2v",
        backend: str = "mujoco",
        plant: Plant | None = None,
        reward: str = "normalized",
        action_type: str = "discrete",
        action_units: str = "normalized",
        render_mode: str | None = None,
        theta0: float | None = None,
        theta_ref: float | None = None,
        omega0: float | None = None,
        episode_steps: int = EPISODE_STEPS,
        reward_floor: float = -math.inf,
        width: int = 640,
        height: int = 480,
        disturbance: Disturbance | None = None,
        **parameters,
    ) -> None:
        spec = get_task(task)
        self.plant = self.base_plant = make_plant(plant, **parameters)
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
        if reward not in rewards.REWARDS:
            raise ValueError(f"unknown reward {reward!r}; valid: {sorted(rewards.REWARDS)}")
        if action_type not in ACTION_TYPES:
            raise ValueError(f"unknown action_type {action_type!r}; valid: {list(ACTION_TYPES)}")
        if action_units not in ACTION_UNITS:
            raise ValueError(f"unknown action_units {action_units!r}; valid: {list(ACTION_UNITS)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: [None, 'rgb_array']")
        if not (isinstance(episode_steps, int) and episode_steps > 0):
            raise ValueError(f"episode_steps must be a positive int, got {episode_steps!r}")
        self.reward_floor = check_floor(reward_floor)
        if disturbance is not None and self.plant.actuation != "torque":
            raise ValueError("a disturbance (mjcyl.disturbance) perturbs a torque: it needs actuation='torque'")
        self.disturbance = None if disturbance == Disturbance() else disturbance  # the default does nothing
        self._offsets = np.zeros(episode_steps)  # N m: the disturbance's n(k) + p(k) of this episode, drawn at reset
        self.theta0 = ANGLE.check("theta0", spec.theta0 if theta0 is None else theta0)
        self.theta_ref = ANGLE.check("theta_ref", spec.theta_ref if theta_ref is None else theta_ref)
        self.omega0 = SPEED.check("omega0", spec.omega0 if omega0 is None else omega0)
        if reward in ("normalized", "graded") and self.theta_ref == self.theta0:
            raise ValueError(f"reward {reward!r} divides by theta_ref - theta0: they must differ")

        self.task, self.reward_name, self.action_type = spec.name, reward, action_type
        self.action_units = action_units
        self.render_mode = render_mode
        self.width, self.height = width, height
        self._renderer = None  # made on the first render()
        self._tau = 0.0  # the torque last applied, for the picture
        self.episode_steps = episode_steps
        self.cylinder = self.plant.cylinder
        if backend == "mujoco":
            self.backend: MujocoBackend | AnalyticBackend = MujocoBackend(self.plant, CONTROL_DT)
        else:
            self.backend = AnalyticBackend(self.plant, CONTROL_DT, ANALYTIC_SUBSTEPS)
        self.tau_max = self.backend.tau_max
        self._reward = rewards.REWARDS[reward]

        self.action_space = action_space(action_type, action_units, self.plant)
        big = np.finfo(np.float32).max  # unbounded in effect; finite so checkers accept it
        self.observation_space = gym.spaces.Box(-big, big, shape=(3,), dtype=np.float32)
        self._steps = 0
        self._diverged = False
        self.broken = None  # how the contact broke, once it did
        self._obs = self._observation()

    # -- Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"theta0", "omega0", "parameters"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; valid: ['omega0', 'parameters', 'theta0']")
        theta = ANGLE.check("theta0", options.get("theta0", self.theta0))
        omega = SPEED.check("omega0", options.get("omega0", self.omega0))
        self._set_plant(self._episode_plant(options.get("parameters") or {}))
        self.backend.reset(theta, omega)
        if self.disturbance is not None:
            self._offsets = self.disturbance.offsets(self.np_random, self.episode_steps, CONTROL_DT, self.tau_max)
        self._tau = 0.0
        self._steps = 0
        self._diverged = False
        self.broken = None
        self._obs = self._observation()
        return self._obs.copy(), self._info(0.0)

    def step(self, action):
        if self._diverged:
            raise RuntimeError("the episode diverged; call reset() before step()")
        if self.broken:
            raise RuntimeError(f"the contact broke ({self.broken}): the episode ended; call reset() before step()")
        command, tau = self.command(action)
        if self.disturbance is not None:  # past the episode's end, its offsets come round again
            command = (self.disturbance.applied(tau, self._offsets[self._steps % self.episode_steps], self.tau_max),)
        self.backend.step(command)
        self._tau = tau
        self._steps += 1
        truncated = self._steps >= self.episode_steps
        observation = self._observation()
        if self.backend.diverged() or not np.isfinite(observation).all():  # float32 overflows before float64
            self._diverged = True
            info = self._info(tau)
            info["diverged"] = True
            return self._obs.copy(), 0.0, False, True, info
        self._obs = observation
        theta, omega = self.backend.theta, self.backend.omega
        reward, terms = self._reward(theta, omega, tau, self.theta_ref, self.theta0)
        if abs(omega) > OMEGA_LIMIT:
            self._diverged = truncated = True
        info = self._info(tau)
        info.update({name: float(value) for name, value in terms.items()})
        terminated = info.get("contact", "rolling") != "rolling"  # no contact label once diverged
        charge = 0.0
        if terminated:
            self.broken = info["contact"]
            penalty = terms["reward_angle"] + terms["reward_velocity"] + terms["reward_torque"]
            charge = float(
                contact_charge(
                    self._reward,
                    self.theta_ref,
                    self.theta0,
                    self.reward_floor,
                    self.episode_steps,
                    penalty,
                    self._steps,
                    self.tau_max,
                )
            )
        info["reward_charge"] = charge
        return self._obs.copy(), float(max(reward, self.reward_floor)) + charge, terminated, truncated, info

    def render(self):
        """rgb_array: the cylinder seen along its axis, an (height, width, 3) uint8 array (mjcyl.render)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from mjcyl.render import Renderer

            self._renderer = Renderer(self.cylinder, self.tau_max, self.theta_ref, self.width, self.height)
        b = self.backend
        return self._renderer.frame(b.theta, b.x, b.z, b.time, self._tau)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- helpers -----------------------------------------------------------------------------
    def _episode_plant(self, parameters: dict) -> Plant:
        unknown = set(parameters) - set(Plant.names())
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}; valid: {sorted(Plant.names())}")
        if parameters.get("actuation", self.base_plant.actuation) != self.base_plant.actuation:
            raise ValueError("the actuation cannot change at reset (it sets the action's meaning); make another env")
        return self.base_plant.replace(**parameters) if parameters else self.base_plant

    def _set_plant(self, plant: Plant) -> None:
        if plant == self.plant:
            return
        self.backend.set_plant(plant)
        self.plant, self.cylinder, self.tau_max = plant, plant.cylinder, self.backend.tau_max
        self.close()  # the picture's cylinder, made again on the next render()

    def command(self, action) -> tuple[tuple[float, ...], float]:
        """Map an action to the actuator's command and the torque it asks for [N m] (with a field:
        the torque at the start of the step): the one place where saturation happens."""
        field = self.plant.actuation == "field"
        if self.action_type == "discrete":
            if isinstance(action, np.ndarray) and action.size == 1:
                action = action.reshape(()).item()
            if not (isinstance(action, int | np.integer) and 0 <= action <= 2):
                raise ValueError(f"invalid action {action!r}: expected 0 (-tau_max), 1 (0) or 2 (+tau_max)")
            level = int(action) - 1
            if not field:
                return (level * self.tau_max,), level * self.tau_max
            return self.plant.discrete_command(level, self.backend.theta), level * self.tau_max
        value = np.asarray(action, dtype=np.float64).reshape(-1)
        if value.shape != (1,) or not np.isfinite(value[0]):
            what = {"si": "field angle in rad" if field else "torque in N m"}.get(self.action_units, "number")
            raise ValueError(f"invalid action {action!r}: expected one finite {what}")
        value = value * self.action_scale
        if not field:
            tau = float(np.clip(value[0], -self.tau_max, self.tau_max))
            return (tau,), tau
        psi = float(np.clip(value[0], -math.pi, math.pi))
        field_command = cast(tuple[float, float], self.plant.field_toward(psi))  # a float angle: floats
        return field_command, self.tau_max * math.sin(psi - self.backend.theta - self.plant.magnet_angle)

    @property
    def action_scale(self) -> float:
        """What a continuous action of 1 is in SI: this episode's τ_max [N m] (π rad with a field), or 1 (si)."""
        return float(action_scale(self.action_units, self.plant))

    def _observation(self) -> np.ndarray:
        return np.array([self.backend.theta, self.backend.omega, self.theta_ref], dtype=np.float32)

    def _info(self, tau: float) -> dict:
        b = self.backend
        info: dict[str, Any] = {
            "theta": b.theta,
            "omega": b.omega,
            "tau": tau,
            "x": b.x,
            "z": b.z,
            "time": b.time,
            "diverged": self._diverged,
        }
        if not self._diverged:
            normal, friction = b.contact_force
            info.update(
                tau_applied=b.actuator_torque,
                normal_force=normal,
                friction_force=friction,
                contact=b.contact(normal, friction),
                **b.diagnostics(),
            )
        return info


def action_space(action_type: str, action_units: str, plant: Plant) -> gym.spaces.Space:
    """The action space of one env (Action Space): the same for any plant but in SI units."""
    if action_type == "discrete":
        return gym.spaces.Discrete(3)
    limit = 1.0 if action_units == "normalized" else math.pi if plant.actuation == "field" else plant.tau_max
    return gym.spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)


def action_scale(action_units: str, plant: Plant) -> ArrayLike:
    """What a continuous action of 1 is in SI: τ_max (π with a field) when normalized, else 1; a
    batch of plants gives an array."""
    if action_units == "si":
        return 1.0
    return math.pi if plant.actuation == "field" else plant.tau_max


def check_floor(reward_floor: float) -> float:
    """A reward floor: a number below +inf (−inf: none)."""
    number = isinstance(reward_floor, int | float) and not isinstance(reward_floor, bool)
    if not (number and not math.isnan(reward_floor) and reward_floor < math.inf):
        raise ValueError(f"reward_floor must be a number below inf (-inf: none), got {reward_floor!r}")
    return float(reward_floor)


def contact_charge(
    reward: Callable,
    theta_ref: ArrayLike,
    theta0: ArrayLike,
    floor: float,
    episode_steps: int,
    penalty: ArrayLike,
    steps: ArrayLike,
    tau_max: ArrayLike,
) -> ArrayLike:
    """n · r_worst − k · r_best (the env's Rewards): with it the return of an episode cut at step k is at most
    n · r_worst less each step's shortfall from r_best. Floats or arrays (one env, or the vector env's)."""
    best = max(float(np.max(reward(theta_ref, 0.0, 0.0, theta_ref, theta0)[0])), floor)  # each reward's greatest
    if math.isfinite(floor):
        worst = floor
    else:  # unbounded below: the broken state held, and never above standing still at the start
        start = reward(theta0, 0.0, tau_max, theta_ref, theta0)[1]
        worst = np.minimum(penalty, start["reward_angle"] + start["reward_velocity"] + start["reward_torque"])
    return episode_steps * worst - steps * best


def make_plant(plant: Plant | None = None, **parameters) -> Plant:
    """`plant` (default: the paper's ideal one) with the values named in `parameters` replaced."""
    unknown = set(parameters) - set(Plant.names())
    if unknown:
        raise TypeError(f"unknown arguments {sorted(unknown)}; the plant's values are {list(Plant.names())}")
    plant = plant or Plant()
    return plant.replace(**parameters) if parameters else plant
