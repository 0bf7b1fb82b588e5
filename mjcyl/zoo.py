"""Gymnasium wrappers for training on the env with RL Zoo (rl_zoo3), and the export of its models.

`mjcyl train` shapes the problem in its vector env and its network (mjcyl.training.train); RL Zoo
builds plain envs from `env_kwargs` and can name only wrappers with plain keyword arguments in its
`env_wrapper` list (hyperparams/dqn.yml, hyperparams/td3.yml). These wrappers do what the project's
training does on top of the env, reusing its code, listed innermost first as the yml files do:

- `TorqueChangePenalty` (continuous algorithms): the reward less a penalty on |a_k − a_(k−1)| (the
  ActionPenalty of mjcyl.training.train, for one env; a in τ_max, the env's action units);
- `ExploringStarts`: episodes started anywhere in the task's region, and the reward scale;
- `LatencyMix`: each episode's reading 0…`latency` steps late (td3-latency's `latency_mix`);
- `SwitchingInputs` (outermost): the network's inputs of mjcyl.control.features as the observation,
  since RL Zoo cannot give a features extractor arguments that depend on the task.

The reward floor and the training episode's length are the env's own arguments (`env_kwargs`).
Because of `SwitchingInputs` a model RL Zoo saves observes the features, not (θ, ω, θ_ref):
`to_mjcyl` turns it into the same network behind mjcyl's `TaskScaling` extractor on the raw
observation, which `mjcyl evaluate --policy` reads as plain data.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.utils import RecordConstructorArgs

from mjcyl.control.features import INPUTS, TaskScaling, scaling_kwargs
from mjcyl.control.trained import INFERENCE_ONLY
from mjcyl.env import EllipticCylinderEnv
from mjcyl.tasks import get_task
from mjcyl.training.config import FAST
from mjcyl.training.train import TrainingStarts, starts


class TorqueChangePenalty(gym.Wrapper, RecordConstructorArgs):
    """The reward less `action_penalty` · |a_k − a_(k−1)| (env reward units; a in τ_max, the env's
    normalized action; a_(−1) = 0 at a start), as `mjcyl train` has it (ActionPenalty)."""

    def __init__(self, env: gym.Env, action_penalty: float = 0.0) -> None:
        if not (math.isfinite(action_penalty) and action_penalty >= 0):
            raise ValueError(f"action_penalty must be a finite number >= 0, got {action_penalty!r}")
        if env.get_wrapper_attr("action_units") != "normalized":
            raise ValueError("TorqueChangePenalty reads actions in τ_max: the env's action_units must be 'normalized'")
        RecordConstructorArgs.__init__(self, action_penalty=action_penalty)
        gym.Wrapper.__init__(self, env)
        self.penalty, self.last = float(action_penalty), 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.last = 0.0
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        obs, reward, terminated, truncated, info = self.env.step(action)
        reward -= self.penalty * abs(a - self.last)
        self.last = a
        return obs, reward, terminated, truncated, info


class ExploringStarts(TrainingStarts, RecordConstructorArgs):
    """Training episodes started at θ uniform over the task's span widened by `explore_margin` [rad]
    and speeds up to an upright's energy plus π/2 rad of full torque, with probability
    `explore_fraction` (else at the task's start), and rewards times `reward_scale`: the `fast`
    config's exploring starts, which are what finds the swing-up (mjcyl.training.train.starts)."""

    def __init__(
        self, env: gym.Env, explore_fraction: float = 0.75, explore_margin: float = 0.3, reward_scale: float = 0.1
    ) -> None:
        RecordConstructorArgs.__init__(
            self, explore_fraction=explore_fraction, explore_margin=explore_margin, reward_scale=reward_scale
        )
        base = _base(env)
        config = FAST.replace(explore_fraction=explore_fraction, explore_margin=explore_margin)
        TrainingStarts.__init__(self, env, starts(config, get_task(base.task), base.plant), reward_scale)


class LatencyMix(gym.Wrapper, RecordConstructorArgs):
    """The observation of `lag` control steps ago, `lag` drawn uniformly from 0…`latency` at each
    reset (the first observation held until then): td3-latency's training sensor, on which a v2v
    hold that drifts out one step late or chatters always one step late holds both ways."""

    def __init__(self, env: gym.Env, latency: int = 1) -> None:
        if not (isinstance(latency, int) and latency >= 1):
            raise ValueError(f"latency must be an int >= 1 (control steps), got {latency!r}")
        RecordConstructorArgs.__init__(self, latency=latency)
        gym.Wrapper.__init__(self, env)
        self.latency, self.lag = latency, 0
        self.readings: deque = deque()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.lag = int(self.np_random.integers(0, self.latency + 1))
        self.readings = deque([obs] * (self.lag + 1), maxlen=self.lag + 1)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.readings.append(obs)
        return self.readings[0].copy(), reward, terminated, truncated, info


def _base(env: gym.Env) -> EllipticCylinderEnv:
    base = env.unwrapped
    if not isinstance(base, EllipticCylinderEnv):
        raise TypeError(f"mjcyl.zoo's wrappers wrap mjcyl's env, got {type(base).__name__}")
    return base


def env_scaling(env: gym.Env, inputs: str = "switching") -> dict:
    """TaskScaling's arguments for the env's task and plant, as `mjcyl train` gives them (make_model)."""
    base = _base(env)
    return scaling_kwargs(base.theta0, base.theta_ref, base.plant.cylinder, base.plant.tau_max, inputs)


class SwitchingInputs(gym.ObservationWrapper, RecordConstructorArgs):
    """The observation replaced by the `fast` network's inputs (mjcyl.training.features.TaskScaling,
    computed by it): the error and speed scaled to the task, with `inputs="switching"` also the
    switching function of time-optimal braking at the target, without which the policies coast into
    the target rather than brake (docs/training.md)."""

    def __init__(self, env: gym.Env, inputs: str = "switching") -> None:
        if inputs not in INPUTS[1:]:
            raise ValueError(f"inputs must be one of {list(INPUTS[1:])}, got {inputs!r}")
        RecordConstructorArgs.__init__(self, inputs=inputs)
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        assert isinstance(space, gym.spaces.Box)  # the env's
        self.scaling = TaskScaling(space, **env_scaling(env, inputs))
        big = np.finfo(np.float32).max  # unbounded in effect; finite so checkers accept it (as the env's)
        self.observation_space = gym.spaces.Box(-big, big, (self.scaling.features_dim,), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.scaling(torch.as_tensor(observation, dtype=torch.float32)[None]).numpy()[0]


def to_mjcyl(
    path: str | Path, out: str | Path, task: str, inputs: str = "switching", backend: str = "analytic"
) -> Path:
    """The RL Zoo model at `path` (DQN or TD3/SAC, trained behind `SwitchingInputs` for `task`, loaded
    with SB3: only for a file you made) saved to `out` as the same network behind mjcyl's
    TaskScaling on the raw observation, with the `mjcyl` record: a policy `mjcyl evaluate --policy`
    reads as plain data and plays exactly as the RL Zoo model (the extractor computes what the wrapper
    did)."""
    import stable_baselines3

    from mjcyl import ENV_ID

    classes: dict[str, Any] = {"dqn": stable_baselines3.DQN, "td3": stable_baselines3.TD3, "sac": stable_baselines3.SAC}
    algo = next((a for a in classes if f"{a}.policies" in _policy_module(path)), None)
    if algo is None:
        raise ValueError(f"{str(path)!r}: not a DQN, TD3 or SAC model")
    cls = classes[algo]
    trained = cls.load(path, device="cpu", custom_objects=INFERENCE_ONLY)
    env = gym.make(ENV_ID, task=task, backend=backend, action_type="discrete" if algo == "dqn" else "continuous")
    policy_kwargs = {
        **trained.policy_kwargs,
        "features_extractor_class": TaskScaling,
        "features_extractor_kwargs": env_scaling(env, inputs),
    }
    model = cls("MlpPolicy", env, policy_kwargs=policy_kwargs, buffer_size=1, learning_starts=0, device="cpu")
    result = model.policy.load_state_dict(trained.policy.state_dict(), strict=False)
    stray = [k for k in result.missing_keys if not k.endswith((".center", ".scale"))]
    if stray or result.unexpected_keys:
        raise ValueError(f"{str(path)!r}: its network does not fit ({stray or result.unexpected_keys})")
    model.mjcyl = {"algo": algo, "task": task, "backend": backend, "config": "rl_zoo3"}
    model.save(out)
    return Path(out)


def _policy_module(path: str | Path) -> str:
    """The module of the policy class named in an SB3 zip's `data` (read as JSON, nothing run)."""
    import json
    import zipfile

    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    return str(data.get("policy_class", {}).get("__module__", ""))


def main(argv: list[str] | None = None) -> None:
    """`python -m mjcyl.zoo MODEL OUT --task T`: to_mjcyl from the command line."""
    import argparse

    from mjcyl.tasks import TASKS

    parser = argparse.ArgumentParser(description="An RL Zoo model of mjcyl's env as a policy mjcyl evaluate reads")
    parser.add_argument("model", type=Path, help="RL Zoo's best_model.zip or final model")
    parser.add_argument("out", type=Path, help="the policy file to write")
    parser.add_argument("--task", required=True, choices=sorted(TASKS), help="the task it was trained on")
    parser.add_argument("--inputs", default="switching", choices=INPUTS[1:], help="SwitchingInputs' inputs")
    args = parser.parse_args(argv)
    print(to_mjcyl(args.model, args.out, args.task, args.inputs))


if __name__ == "__main__":
    main()
