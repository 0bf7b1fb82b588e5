"""`mjcyl train`: one policy per task with stable-baselines3 (DQN on the three actions, or SAC, TD3
or PPO on a continuous torque in units of τ_max), in a run folder that can be resumed.

DIR/ holds best.zip, final.zip, log.csv (a row per episode), eval.csv (a row per evaluation),
tb/ (TensorBoard), curve.png,
config.json (the exact config, task, backend, seed and library versions) and checkpoint/.
"""

from __future__ import annotations

import io
import json
import math
import platform
import secrets
import time
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

from analytic import Plant
from mjcyl.control.features import BenchInputs, TaskScaling, bench_kwargs, scaling_kwargs
from mjcyl.control.trained import algorithm_class
from mjcyl.env import BACKENDS, EllipticCylinderEnv, make_plant
from mjcyl.files import json_default, write_atomic
from mjcyl.lab import SUCCESS_BY
from mjcyl.tasks import Task, get_task
from mjcyl.timing import CONTROL_DT
from mjcyl.training.callbacks import (
    Checkpoint,
    CheckpointError,
    EpisodeEpsilon,
    EpisodeLog,
    Evaluation,
    SensorEvaluation,
    StoppingRule,
    read_checkpoint,
    save_atomic,
)
from mjcyl.training.config import FAST, TrainConfig
from mjcyl.training.es import polish, settle_by
from mjcyl.training.td3 import SearchTD3
from mjcyl.vec_env import AnalyticVecEnv, Starts
from mjcyl.vec_mujoco import MujocoVecEnv


class ActionPenalty(VecEnvWrapper):
    """The reward less `penalty` · |a_k − a_(k−1)| for the continuous algorithms (a in τ_max, the envs'
    units; in the env's reward units, before `reward_scale`; a_(−1) = 0 at a start)."""

    def __init__(self, venv: VecEnv, penalty: float, reward_scale: float = 1.0) -> None:
        super().__init__(venv)
        self.penalty, self.reward_scale = penalty, reward_scale
        self.last = np.zeros(venv.num_envs)

    def reset(self) -> VecEnvObs:
        self.last[:] = 0.0
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs), -1.0, 1.0)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        rewards = rewards - (self.reward_scale * self.penalty * np.abs(self.actions - self.last)).astype(np.float32)
        self.last = np.where(dones, 0.0, self.actions)
        return obs, rewards, dones, infos


def default_run_dir(task: str, backend: str, config: TrainConfig, seed: int) -> Path:
    return Path("runs") / f"{task}-{backend}-{config.name}-s{seed}"


def starts(config: TrainConfig, task: Task, plant: Plant) -> Starts | None:
    """The exploring-start region: θ over the task's span widened by explore_margin on each side, and
    energies up to an upright's plus π/2 rad of full torque (what the DP grid covers, too)."""
    if config.explore_fraction <= 0:
        return None
    lo = min(task.theta0, task.theta_ref) - config.explore_margin
    hi = max(task.theta0, task.theta_ref) + config.explore_margin
    # a float: one θ, on one cylinder (potential_energy takes arrays too)
    energy_max = cast(float, plant.cylinder.potential_energy(math.pi / 2)) + plant.tau_max * math.pi / 2
    return Starts(lo, hi, energy_max, p_task=1.0 - config.explore_fraction)


class TrainingStarts(gym.Wrapper):
    """For a single env (the MuJoCo backend): starts episodes and scales the reward as AnalyticVecEnv
    does (the env has the floor), so both backends train on the same problem."""

    def __init__(self, env: gym.Env, starts: Starts | None, reward_scale: float):
        super().__init__(env)
        self.starts, self.reward_scale = starts, reward_scale

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        s = self.starts
        if options is None and s is not None and self.np_random.random() >= s.p_task:
            theta, omega = s.sample(self.np_random, 1, self.env.unwrapped.cylinder)
            obs, info = self.env.reset(options={"theta0": float(theta[0]), "omega0": float(omega[0])})
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, self.reward_scale * reward, terminated, truncated, info


def make_vec_env(config: TrainConfig, task: Task, backend: str, plant: Plant) -> VecEnv:
    """The training envs: N analytic envs in one numpy call, N MuJoCo envs on threads (mjcyl.vec_mujoco),
    or one analytic env in a DummyVecEnv (the scalar env is about 20x faster than numpy on arrays of one)."""
    region = starts(config, task, plant)
    action_type = "discrete" if config.algo == "dqn" else "continuous"
    if backend == "mujoco" or config.n_envs > 1:
        vector = MujocoVecEnv if backend == "mujoco" else AnalyticVecEnv
        venv = vector(
            config.n_envs,
            task,
            plant,
            action_type=action_type,
            reward=config.reward,
            episode_steps=config.episode_steps,
            starts=region,
            reward_scale=config.reward_scale,
            reward_floor=config.reward_floor,
            **config.env_kwargs(),
        )
    else:  # one analytic env
        if config.env_kwargs() != FAST.env_kwargs():
            raise ValueError("ranges, noise, latency, previous action, history, targets: train on a vector env only")

        def one() -> gym.Env:
            env = EllipticCylinderEnv(
                task=task,
                backend="analytic",
                plant=plant,
                reward=config.reward,
                episode_steps=config.episode_steps,
                reward_floor=config.reward_floor,
                action_type=action_type,
            )
            return TrainingStarts(env, region, config.reward_scale)

        venv = DummyVecEnv([one])
    if config.algo != "dqn" and config.action_penalty:
        venv = ActionPenalty(venv, config.action_penalty, config.reward_scale)
    return VecMonitor(venv)


def algorithm(config: TrainConfig):
    """The class that trains `config`: SB3's, or SearchTD3 where a TD3 config adds to the actor's loss."""
    if config.algo == "td3" and (config.saturation_penalty or config.action_search):
        return SearchTD3
    return algorithm_class(config.algo)


def make_model(config: TrainConfig, venv: VecEnv, task: Task, plant: Plant, seed: int, tb: Path | None):
    """The config's SB3 algorithm on `venv`, with the task's input scaling (mjcyl.control.features)."""
    policy_kwargs: dict = {"net_arch": list(config.net_arch), "activation_fn": torch.nn.ReLU}
    if config.inputs == "bench":  # scaled for the plant trained on (nominal, where ranges draw around it)
        policy_kwargs["features_extractor_class"] = BenchInputs
        policy_kwargs["features_extractor_kwargs"] = bench_kwargs(plant, config.history, CONTROL_DT)
    elif config.inputs != "raw":
        policy_kwargs["features_extractor_class"] = TaskScaling
        policy_kwargs["features_extractor_kwargs"] = scaling_kwargs(
            task.theta0, task.theta_ref, plant.cylinder, plant.tau_max, config.inputs, int(config.previous_action)
        )
    common = {
        "learning_rate": config.learning_rate,
        "gamma": config.gamma,
        "batch_size": config.batch_size,
        "policy_kwargs": policy_kwargs,
        "tensorboard_log": str(tb) if tb else None,
        "seed": seed,
        "device": "cpu",
    }
    off_policy = {
        "buffer_size": config.buffer_size,
        "learning_starts": config.learning_starts,
        "tau": config.tau,
        "train_freq": config.train_freq,
        "gradient_steps": config.gradient_steps,
        "n_steps": config.n_steps,
    }
    specific: dict[str, Any]  # keyword arguments of the algorithm's class
    if config.algo == "ppo":
        policy_kwargs["log_std_init"] = config.log_std_init
        specific = {
            "n_steps": config.rollout_steps,
            "n_epochs": config.n_epochs,
            "gae_lambda": config.gae_lambda,
            "clip_range": config.clip_range,
            "use_sde": config.use_sde,
        }
    elif config.algo == "sac":
        if config.use_sde:
            policy_kwargs["log_std_init"] = config.log_std_init
        specific = {
            **off_policy,
            "ent_coef": config.ent_coef,
            "target_entropy": config.target_entropy,
            "target_update_interval": config.target_update_interval,
            "use_sde": config.use_sde,
        }
    elif config.algo == "td3":
        noise = NormalActionNoise(np.zeros(1), np.full(1, config.action_noise)) if config.action_noise else None
        specific = {
            **off_policy,
            "action_noise": noise,
            "policy_delay": config.policy_delay,
            "target_policy_noise": config.target_policy_noise,
            "target_noise_clip": config.target_noise_clip,
        }
        if algorithm(config) is SearchTD3:
            specific.update(
                saturation_penalty=config.saturation_penalty,
                action_search=config.action_search,
                search_weight=config.search_weight,
            )
    else:
        specific = {**off_policy, "target_update_interval": config.target_update_interval}
    model = algorithm(config)("MlpPolicy", venv, **specific, **common)
    if config.algo == "dqn":
        model.exploration_schedule = EpisodeEpsilon(config.eps_start, config.eps_min, config.eps_decay)
    return model


def train(
    task: str | Task,
    backend: str = "analytic",
    config: TrainConfig | None = None,
    seed: int = 0,
    timesteps: int | None = None,
    out: Path | None = None,
    resume: bool = False,
    progress: bool = True,
    trust_checkpoint: bool = False,
    plant: Plant | None = None,
    **parameters,
) -> dict:
    """Train the config's algorithm (DQN by default) on `task` for `plant` (default the ideal one;
    `parameters` replace its values by name, as the env's) and return a summary (also written to
    DIR/summary.json). With `resume`, go
    on from the checkpoint in `out`, which is unpickled: it must be one this user's mjcyl wrote
    (signed), unless `trust_checkpoint`."""
    config = config or FAST
    spec = get_task(task)  # the one lookup: everything below gets the Task
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
    timesteps = config.timesteps if timesteps is None else timesteps
    if timesteps <= 0:
        raise ValueError(f"timesteps must be > 0, got {timesteps}")
    plant = make_plant(plant, **parameters)
    out = Path(out) if out is not None else default_run_dir(spec.name, backend, config, seed)
    asked = {"task": spec.name, "backend": backend, "seed": seed, "config": config.to_dict(), "plant": plant.to_dict()}
    checkpoint = read_checkpoint(out / "checkpoint", trust=trust_checkpoint) if resume else None
    started = (out / "log.csv").exists()
    if resume and checkpoint is None:
        hint = " (it stopped before its first checkpoint, at checkpoint_freq env steps)" if started else ""
        raise FileNotFoundError(
            f"--resume: no checkpoint in {str(out / 'checkpoint')!r} to resume from{hint}; "
            "delete the folder to start it again, or give another --out"
        )
    if not resume and started:
        how = (
            "pass --resume to continue it"
            if (out / "checkpoint" / "checkpoint.json").is_file()
            else ("it has no checkpoint to resume (it stopped before its first one): delete the folder")
        )
        raise FileExistsError(f"{str(out)!r} already holds a run; {how}, or give another --out")
    if checkpoint is not None:
        _check_resumable(checkpoint, asked, out, timesteps, es_next=config.es_at_budget)
    out.mkdir(parents=True, exist_ok=True)

    torch.set_num_threads(1)  # small networks: one thread is fastest here, and results do not depend on cores
    # the run's identity, signed into each checkpoint: a checkpoint resumes only the run that wrote it
    identity = checkpoint["run"] if checkpoint is not None else {"id": secrets.token_hex(8), **asked}
    run = {**identity, "timesteps": timesteps, "versions": _versions()}
    if checkpoint is None:
        write_atomic(out / "config.json", lambda f: f.write(json.dumps(run, indent=1).encode()))
    venv = make_vec_env(config, spec, backend, plant)
    if checkpoint is None:
        model = make_model(config, venv, spec, plant, seed, out / "tb")
    else:
        model = _load_checkpoint(checkpoint, config, venv)
    model.mjcyl = {
        "algo": config.algo,
        "task": spec.name,
        "backend": backend,
        "plant": plant.to_dict(),
        "config": config.name,
        "seed": seed,
    }

    epsilon = model.exploration_schedule if config.algo == "dqn" else None
    select_reward = config.select == "reward"
    log = EpisodeLog(
        out / "log.csv", epsilon, config.reward_scale, timesteps, out / "best.zip" if select_reward else None, progress
    )
    callbacks: dict = {"log": log}
    if not select_reward:
        action_type = "discrete" if config.algo == "dqn" else "continuous"
        rule = StoppingRule(config.patience, config.min_gain)
        common = (config.eval_freq, out / "best.zip", rule, log, out / "eval.csv")
        if config.eval_cylinders > 0:
            eval_kwargs = {
                "num_envs": config.eval_cylinders,
                "task": spec,
                "plant": plant,
                "action_type": action_type,
                **config.env_kwargs(),
            }
            callbacks["evaluation"] = SensorEvaluation(
                eval_kwargs,
                *common,
                handover=(SUCCESS_BY, config.es_after) if config.es_directions else None,  # every cylinder held
            )
        else:
            eval_kwargs = {"task": spec, "backend": backend, "plant": plant, "action_type": action_type}
            callbacks["evaluation"] = Evaluation(
                eval_kwargs,
                *common,
                config.hold_band,
                config.hold_latency,
                (settle_by(spec, plant), config.es_after) if config.es_directions else None,
            )
    keeper = Checkpoint(out / "checkpoint", config.checkpoint_freq, callbacks, identity)
    if checkpoint is not None:
        try:
            log.restore(checkpoint["log"], checkpoint["timesteps"])  # with the episode count (and so DQN's ε)
            if "evaluation" in callbacks:
                callbacks["evaluation"].restore(checkpoint["evaluation"], checkpoint["timesteps"])
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as error:  # only a trusted one gets here
            raise CheckpointError(
                f"{str(out / 'checkpoint' / 'checkpoint.json')!r}: its callbacks' state cannot be restored "
                f"({type(error).__name__}: {error}); delete the run folder, or start a new run with another --out"
            ) from None
        keeper.last = checkpoint["checkpoint_last"]

    start = time.perf_counter()
    in_es = checkpoint is not None and "es" in checkpoint
    learning = not in_es and model.num_timesteps < timesteps  # else a resume at TD3's budget: ES is next
    try:
        if learning:
            model.learn(
                total_timesteps=timesteps - model.num_timesteps if checkpoint else timesteps,
                callback=CallbackList([*callbacks.values(), keeper]),
                reset_num_timesteps=checkpoint is None,
                tb_log_name=config.algo,
            )
    finally:
        log.close()  # the bar's line ends before anything else is printed, also when learn() raised
    evaluation: Evaluation | None = callbacks.get("evaluation")
    if config.es_directions:
        if evaluation is None:  # select "reward" runs no evaluations
            raise ValueError("es_directions needs select 'metrics': ES keeps best.zip by the evaluations")
        spent = config.es_at_budget and model.num_timesteps >= timesteps
        if in_es or evaluation.swung_up is not None or spent:  # ES takes over at the handover, or then
            how = "goes on" if in_es else f"starts from best.zip after {model.num_timesteps:,} env steps"
            log.say(f"evolution strategies on the actor {how}")
            resumed = checkpoint if in_es else None
            polish(
                model, config, spec, plant, seed, evaluation, keeper, log, out / "best.zip", progress, resumed, learning
            )
    seconds = time.perf_counter() - start
    save_atomic(model, out / "final.zip")
    keeper.save()

    from mjcyl import plots

    plots.training_curve(
        out / "log.csv",
        out / "eval.csv",
        out / "curve.png",
        f"{config.algo.upper()} {config.name} on {spec.name} ({backend}), seed {seed}",
    )
    summary = {
        **{k: run[k] for k in ("task", "backend", "seed")},
        "algo": config.algo,
        "config": config.name,
        "timesteps": model.num_timesteps,
        "episodes": log.episodes,
        "wall_s": round(log.elapsed, 2),
        "this_session_s": round(seconds, 2),
        "steps_per_s": round((model.num_timesteps - (checkpoint or {}).get("timesteps", 0)) / seconds, 1),
        "out": str(out),
    }
    stopped = callbacks["evaluation"].rule.stopped if "evaluation" in callbacks else None
    budget = f"ES's {config.es_generations} generations were run" if "es" in keeper.parts else None
    summary["stopped"] = stopped or budget or f"the budget of {timesteps:,} env steps was used"
    if "evaluation" in callbacks:
        summary["best"] = callbacks["evaluation"].best
        summary["criterion"] = callbacks["evaluation"].criterion
    else:
        summary["best_mean_reward"] = log.best_reward
    write_atomic(out / "summary.json", lambda f: f.write(json.dumps(summary, indent=1, default=json_default).encode()))
    best = summary.get("best")
    unmet = callbacks["evaluation"].unmet() if "evaluation" in callbacks else None  # its own line, the last
    log.say(
        f"stopped after {model.num_timesteps:,} env steps, {log.elapsed:.0f} s: {summary['stopped']}"
        + (f"; best.zip: ISE {best['ise']:.4f} at {best['timesteps']:,} steps" if best else "")
        + (f"\n{unmet}" if unmet else "")
    )
    return summary


def _check_resumable(checkpoint: dict, asked: dict, out: Path, timesteps: int, es_next: bool = False) -> None:
    """Refuse a checkpoint of another run: other settings than those asked, or another run's id than
    config.json's (a checkpoint copied between run folders). `es_next`: ES follows TD3's budget, so a
    checkpoint at the budget resumes into ES."""
    claimed = checkpoint["run"]
    differ = sorted(key for key in asked if json.dumps(claimed.get(key)) != json.dumps(asked[key]))
    if differ:
        raise ValueError(f"--resume: the run in {str(out)!r} was started with other {', '.join(differ)}")
    try:
        saved = json.loads((out / "config.json").read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        saved = None
    if not isinstance(saved, dict) or saved.get("id") != claimed.get("id"):
        raise CheckpointError(
            f"--resume: the checkpoint in {str(out / 'checkpoint')!r} is not this run's (its run id "
            f"{claimed.get('id')!r} is not the one in config.json): it was copied from another run folder; "
            "resume it there, or start a new run"
        )
    if timesteps <= checkpoint["timesteps"] and "es" not in checkpoint and not es_next:  # ES's runs by generations
        raise ValueError(f"--resume: the run already has {checkpoint['timesteps']} steps; ask for more --timesteps")


def _load_checkpoint(checkpoint: dict, config: TrainConfig, venv: VecEnv):
    """The model (and replay buffer) from the checkpoint's bytes, the very ones its signature checked."""
    # replay_buffer_class None: SB3 sets up the n-step buffer from n_steps again (load_replay_buffer
    # then brings back its contents); the saved class would make it warn that n_steps is ignored
    off_policy = config.algo != "ppo"
    custom = {"replay_buffer_class": None} if off_policy else {}
    files = checkpoint["files"]
    try:
        model = algorithm(config).load(io.BytesIO(files["model.zip"]), env=venv, device="cpu", custom_objects=custom)
        if off_policy and "replay.pkl" in files:  # none in ES's phase
            model.load_replay_buffer(io.BytesIO(files["replay.pkl"]))
    except Exception as error:  # only a trusted file gets here: SB3 raises many kinds for one it cannot read
        raise CheckpointError(
            f"the checkpoint in {str(checkpoint['folder'])!r} cannot be loaded ({type(error).__name__}: {error}); "
            "delete the run folder, or start a new run with another --out"
        ) from None
    if config.algo == "dqn":
        model.exploration_schedule = EpisodeEpsilon(config.eps_start, config.eps_min, config.eps_decay)
    return model


def _versions() -> dict:
    import mujoco
    import stable_baselines3

    import mjcyl

    return {
        "mjcyl": mjcyl.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }
