"""What runs alongside SB3's learner: the paper's ε schedule (DQN), the episode log, evaluation with
best-model selection and early stop, and atomic checkpoints for --resume.

SB3 calls each callback once per `step()` of the vectorized env, i.e. every n_envs transitions, so
all frequencies here are in env steps (`num_timesteps`), never in callback calls.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import time
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from mjcyl.control.trained import make_policy_controller, policy_actions
from mjcyl.env import EllipticCylinderEnv
from mjcyl.files import replacing, sign, signed, write_atomic
from mjcyl.metrics import SETTLE_BAND
from mjcyl.paper import beats_paper_rl, reported
from mjcyl.rollout import rollout
from mjcyl.tasks import get_task

if TYPE_CHECKING:
    from tqdm.auto import tqdm

EVAL_COLUMNS = ("ise", "itse", "settling_time", "error_band", "torque_variation", "beats_paper")
LOG_COLUMNS = ("episode", "timesteps", "wall_s", "return", "mean_reward", "length", "epsilon", *EVAL_COLUMNS)
EVAL_LOG_COLUMNS = ("timesteps", "wall_s", *EVAL_COLUMNS, "new_best")


class EpisodeEpsilon:
    """ε ← max(ε_min, decay · ε) after every finished episode (the paper's schedule; SB3's own is linear
    in timesteps). It is installed as the model's `exploration_schedule`, which SB3 queries every step;
    the episode count goes into each checkpoint, so a resumed run goes on with the ε it had."""

    def __init__(self, start: float, minimum: float, decay: float) -> None:
        if not (0 <= minimum <= start <= 1 and 0 < decay <= 1):
            raise ValueError(
                f"need 0 <= eps_min <= eps_start <= 1 and 0 < eps_decay <= 1, got {start}, {minimum}, {decay}"
            )
        self.start, self.minimum, self.decay = start, minimum, decay
        self.episodes = 0

    @property
    def value(self) -> float:
        return max(self.minimum, self.start * self.decay**self.episodes)

    def __call__(self, progress_remaining: float) -> float:
        return self.value


def save_atomic(model, path: Path) -> None:
    """model.save to a temporary name beside `path`, then rename: neither a kill nor a full disk leaves
    half a file, or a temporary one, behind."""
    with replacing(path) as temp:
        model.save(temp)


def field(state: dict, key: str, *kinds: type):
    """state[key] if it is of one of `kinds` (a flag is no number), else TypeError: a checkpoint's
    state, told apart from a wrongly edited one before it is used."""
    value = state[key]
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        raise TypeError(f"{key} is {value!r}, not {' or '.join(kind.__name__ for kind in kinds)}")
    return value


class EpisodeLog(BaseCallback):
    """One CSV row per finished episode (its return and mean reward in the env's own reward units, its
    length, ε (DQN; blank for the others), and the latest evaluation if one ran since the last row;
    all evaluations are in the Evaluation callback's own CSV), the paper's ε per episode, a
    progress bar, and — for `select="reward"` — best.zip: the model at the end of the training episode
    with the highest mean reward, as the paper keeps."""

    def __init__(
        self,
        path: Path,
        epsilon: EpisodeEpsilon | None,
        reward_scale: float,
        total: int,
        best_path: Path | None = None,
        progress: bool = True,
    ) -> None:
        super().__init__()
        self.path, self.epsilon, self.reward_scale = path, epsilon, reward_scale
        self.total, self.best_path, self.progress = total, best_path, progress
        self.best_reward = -np.inf
        self.episodes = 0
        self.pending_eval: dict | None = None
        self.elapsed = 0.0  # wall seconds of training, over resumes
        self._recent: deque[float] = deque(maxlen=20)
        self._bar: tqdm | None = None  # the progress bar, from the start of training until close()
        self.rule: StoppingRule | None = None  # the evaluations' rule (follow()): the bar says where it stands
        self.eval_freq = 0

    def follow(self, rule: StoppingRule, eval_freq: int) -> None:
        """Show `rule` on the bar: where it may end the run, the budget is a ceiling, with no ETA."""
        self.rule, self.eval_freq = rule, eval_freq

    @property
    def may_stop_early(self) -> bool:
        return self.rule is not None and self.rule.patience >= 0

    def rule_note(self) -> str:
        """Where the stopping rule stands, for the bar ('' where only the budget ends the run)."""
        rule = self.rule
        if rule is None or rule.patience < 0:
            return ""
        if rule.criterion is None:
            return "paper not beaten yet: the budget is a ceiling"
        left = rule.patience + 1 - rule.stale  # evaluations without a gain before the rule stops the run
        gain = f" a {100 * rule.min_gain:g} % gain" if rule.min_gain else " a new best"
        return f"paper beaten: stops after {left} more evals ({left * self.eval_freq:,} steps) without{gain}"

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._return, self._length = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._start = time.perf_counter() - self.elapsed
        new = not self.path.is_file()
        self._file = self.path.open("a", newline="")
        self._csv = csv.writer(self._file)
        if new:
            self._csv.writerow(LOG_COLUMNS)
        from tqdm.auto import tqdm

        # the stopping rule may end the run long before the budget: no ETA toward it, and "at most"
        ceiling = "{l_bar}{bar}| {n_fmt}/{total_fmt} at most [{elapsed}, {rate_fmt}{postfix}]"
        self._bar = tqdm(
            total=self.total,
            initial=self.num_timesteps,
            unit="step",
            unit_scale=True,
            disable=not self.progress,
            bar_format=ceiling if self.may_stop_early else None,
        )

    def _on_step(self) -> bool:
        rewards = self.locals["rewards"] / self.reward_scale
        self._return += rewards
        self._length += 1
        self.elapsed = time.perf_counter() - self._start
        ended = np.flatnonzero(self.locals["dones"])
        for i in ended:
            self.episodes += 1
            if self.epsilon is not None:
                self.epsilon.episodes = self.episodes
            mean = self._return[i] / self._length[i]
            self._recent.append(mean)
            row = [self.episodes, self.num_timesteps, f"{self.elapsed:.2f}", f"{self._return[i]:.6g}"]
            row += [f"{mean:.6g}", int(self._length[i]), f"{self.epsilon.value:.5f}" if self.epsilon else ""]
            evaluation, self.pending_eval = self.pending_eval or {}, None
            row += [_cell(evaluation.get(name)) for name in EVAL_COLUMNS]
            self._csv.writerow(row)
            if self.best_path is not None and mean > self.best_reward:
                self.best_reward = mean
                save_atomic(self.model, self.best_path)
            self._return[i], self._length[i] = 0.0, 0
        if ended.size:
            self._file.flush()  # whole rows on disk, so a checkpoint never names rows that were lost
        assert self._bar is not None  # _on_training_start made it; close() comes after the last step
        self._bar.update(self.num_timesteps - self._bar.n)
        self._bar.set_postfix_str(self._postfix(), refresh=False)
        return True

    def _postfix(self) -> str:
        """The bar's tail: the recent episodes, and where the stopping rule stands."""
        parts = []
        if self._recent:
            eps = f", eps {self.epsilon.value:.3f}" if self.epsilon is not None else ""
            parts.append(f"episodes {self.episodes}, reward {np.mean(self._recent):.3g}{eps}")
        return "; ".join([*parts, self.rule_note()] if self.may_stop_early else parts)

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """End the progress bar's line and the log (also when training raised: SB3 then skips
        _on_training_end)."""
        if self._bar is not None:
            self._bar.close()
            self._file.close()
            self._bar = None

    def say(self, line: str) -> None:
        """A line for the user, above the progress bar (nothing without progress)."""
        if self.progress:
            from tqdm.auto import tqdm

            tqdm.write(line)

    def state(self) -> dict:
        return {"best_reward": self.best_reward, "elapsed": self.elapsed, "episodes": self.episodes}

    def restore(self, state: dict, timesteps: int) -> None:
        """Take the state saved with a checkpoint at `timesteps` (and DQN's ε with its episode
        count), and drop log rows written after it."""
        self.best_reward = field(state, "best_reward", float, int, type(None))
        self.elapsed, self.episodes = field(state, "elapsed", float, int), field(state, "episodes", int)
        if self.epsilon is not None:
            self.epsilon.episodes = self.episodes
        truncate_csv(self.path, timesteps)


class StoppingRule:
    """What a run's evaluations, in order, decide: which one best.zip keeps (one that beats the
    paper's DQN before one that does not, then the lower ISE), and when to stop. Once the paper is
    beaten, training stops after `patience` evaluations in a row that do not lower the best ISE by
    more than `min_gain` (a fraction of it); patience -1 never stops. A pure function of the
    evaluations, so scripts/stopping_rule.py replays it over runs that never stopped."""

    def __init__(self, patience: int, min_gain: float) -> None:
        if patience < -1 or not (0 <= min_gain < 1):
            raise ValueError(f"need patience >= -1 and 0 <= min_gain < 1, got {patience}, {min_gain}")
        self.patience, self.min_gain = patience, min_gain
        self.best: dict | None = None  # the best evaluation's metrics, with its timesteps and wall_s
        self.criterion: dict | None = None  # the first evaluation that beat the paper: timesteps, wall_s
        self.stale = 0  # evaluations since the best ISE last fell by more than min_gain
        self.stopped: str | None = None  # why the rule stopped the run

    def update(self, metrics: dict) -> bool:
        """Take one evaluation (metrics with beats_paper, timesteps and wall_s); True if it is the new best."""
        best, beats, ise = self.best, metrics["beats_paper"], metrics["ise"]
        if best is None:
            new_best = gain = True
        else:
            new_best = (not beats, ise) < (not best["beats_paper"], best["ise"])
            gain = new_best and (beats != best["beats_paper"] or ise < (1 - self.min_gain) * best["ise"])
        if beats and self.criterion is None:
            self.criterion = {"timesteps": metrics["timesteps"], "wall_s": metrics["wall_s"]}
        self.stale = 0 if gain else self.stale + 1
        if new_best:
            self.best = dict(metrics)
        if self.patience >= 0 and self.criterion is not None and self.stale > self.patience:
            assert self.best is not None  # the first update made it
            by = f" by more than {100 * self.min_gain:g} %" if self.min_gain else ""
            self.stopped = (
                f"the paper was beaten at {self.criterion['timesteps']:,} steps, and none of the {self.stale} "
                f"evaluations since the last gain lowered the best ISE ({self.best['ise']:.4f}){by}"
            )
        return new_best

    def state(self) -> dict:
        return {"best": self.best, "criterion": self.criterion, "stale": self.stale}

    def restore(self, state: dict) -> None:
        self.best, self.criterion = field(state, "best", dict, type(None)), field(state, "criterion", dict, type(None))
        if self.best is not None:
            field(self.best, "ise", float, int), field(self.best, "beats_paper", bool)
        self.stale = field({"stale": state.get("stale", state.get("since_best", 0))}, "stale", int)  # since_best: older


class Evaluation(BaseCallback):
    """Every `eval_freq` env steps, one greedy episode from the task's start in a fresh env (the
    training backend, the env's full 2048 steps), scored with the paper's metrics and logged to `path`
    (a CSV row per evaluation); best.zip and the stop are the StoppingRule's. With `hold_band` [rad]
    > 0, beating the paper also asks for a hold within it (the error band), and with `hold_latency`
    > 0 for a second episode, its sensor that many steps late, that settles too (by 3 s, to the end:
    the lab set's success in mjcyl.lab). The first evaluation
    that beats the paper, and the stop, are said above the progress bar."""

    def __init__(
        self,
        env_kwargs: dict,
        eval_freq: int,
        best_path: Path,
        rule: StoppingRule,
        log: EpisodeLog,
        path: Path,
        hold_band: float = 0.0,
        hold_latency: int = 0,
        handover: tuple[float, int] | None = None,
    ) -> None:
        super().__init__()
        self.env_kwargs, self.eval_freq, self.best_path, self.path = env_kwargs, eval_freq, best_path, path
        self.rule, self.log, self.hold_band, self.hold_latency = rule, log, hold_band, hold_latency
        self.handover = handover  # (settle_by s, after env steps): see handing_over
        self.swung_up: int | None = None  # env steps at the first evaluation that settled by settle_by
        self.last = 0
        log.follow(rule, eval_freq)

    @property
    def handing_over(self) -> bool:
        """With `handover` (settle_by, after): `after` env steps have passed since the first evaluation
        that settled by settle_by, so training stops here for its next phase (mjcyl.training.es)."""
        if self.swung_up is None:
            return False
        assert self.handover is not None  # record sets swung_up only with a handover
        return self.num_timesteps >= self.swung_up + self.handover[1]

    @property
    def best(self) -> dict | None:
        return self.rule.best

    @property
    def criterion(self) -> dict | None:
        return self.rule.criterion

    def evaluate(self) -> dict:
        env = EllipticCylinderEnv(**self.env_kwargs)
        controller = make_policy_controller(self.model, env.theta_ref, env.tau_max)
        metrics = rollout(env, controller).metrics()
        c = env.cylinder
        held = not self.hold_band or metrics["error_band"] <= self.hold_band
        beats = held and beats_paper_rl(env.task, metrics, c.mass, c.a, c.b)
        if beats and self.hold_latency:  # only then: the second episode costs as much as the first
            from mjcyl.lab import SUCCESS_BY
            from mjcyl.wrappers import Latency

            late = rollout(Latency(env, self.hold_latency), controller).metrics()["settling_time"]
            beats = late is not None and late <= SUCCESS_BY  # held, as the lab set's success: by 3 s, to the end
        metrics["beats_paper"] = beats
        return metrics

    def _on_step(self) -> bool:
        if self.handing_over:
            return False
        if self.num_timesteps - self.last < self.eval_freq:
            return True
        self.last = self.num_timesteps
        self.record()
        return self.rule.stopped is None and not self.handing_over

    def record(self) -> dict:
        """Evaluate the model now (at `num_timesteps`), log it, and let the rule take it."""
        m = self.evaluate()
        self.log.pending_eval = m
        for name in ("ise", "itse", "error_band", "torque_variation"):
            self.logger.record(f"eval/{name}", m[name])
        self.logger.record("eval/settling_time", np.nan if m["settling_time"] is None else m["settling_time"])
        where = {"timesteps": self.num_timesteps, "wall_s": round(self.log.elapsed, 2)}
        beaten_before = self.rule.criterion is not None
        new_best = self.rule.update({**m, **where})
        if new_best:
            save_atomic(self.model, self.best_path)
        if self.rule.criterion is not None and not beaten_before:
            self.log.say(
                f"{self.met()} after {self.num_timesteps:,} env steps, {where['wall_s']:.0f} s: "
                f"ISE {m['ise']:.4f}, settling {m['settling_time']:.2f} s; training on while the ISE improves"
            )
        new = not self.path.is_file()
        with self.path.open("a", newline="") as f:
            if new:
                csv.writer(f).writerow(EVAL_LOG_COLUMNS)
            values = [where["timesteps"], where["wall_s"], *(m[name] for name in EVAL_COLUMNS), new_best]
            csv.writer(f).writerow([_cell(v) for v in values])
        settled = m["settling_time"]
        if self.handover and self.swung_up is None and settled is not None and settled <= self.handover[0]:
            self.swung_up = self.num_timesteps
        return m

    def met(self) -> str:
        """What meeting the criterion is called in the run's log."""
        return "beat the paper's DQN" + (f", holding within {1e3 * self.hold_band:g} mrad," if self.hold_band else "")

    def unmet(self) -> str | None:
        """The run's last word on its criterion: a line saying what best.zip lacks, or None if it meets it."""
        best = self.rule.best
        if best is None:
            return f"no evaluation ran (one every {self.eval_freq:,} env steps): there is no best.zip, only final.zip"
        return None if best["beats_paper"] else f"best.zip does not meet the criterion: {self.lacks(best)}"

    def lacks(self, best: dict) -> str:
        """What the evaluation `best` lacks to beat the paper's DQN (beats_paper_rl and the hold's goals)."""
        plant = self.env_kwargs["plant"]
        paper = reported("RL", get_task(self.env_kwargs["task"]).name, plant.mass, plant.a, plant.b)
        if paper is None:
            return f"the paper reports nothing for this cylinder (m {1e3 * plant.mass:g} g, a {1e3 * plant.a:g} mm)"
        lacking, settling = [], best["settling_time"]
        if settling is None:
            lacking.append(f"it never settles within {SETTLE_BAND:g} rad")
        elif paper.settling_time is not None and settling > paper.settling_time:
            lacking.append(f"it settles at {settling:.2f} s, after the paper's DQN ({paper.settling_time:g} s)")
        if paper.ise is not None and best["ise"] > paper.ise:
            lacking.append(f"ISE {best['ise']:.4g}, above the paper's DQN's {paper.ise:g}")
        if self.hold_band and best["error_band"] > self.hold_band:
            lacking.append(f"error band {best['error_band']:.3g} rad, beyond {1e3 * self.hold_band:g} mrad")
        if not lacking and self.hold_latency:
            lacking.append(f"with the sensor {self.hold_latency} step(s) late it does not settle by 3 s")
        return "; ".join(lacking) or "it does not beat the paper's DQN"

    def state(self) -> dict:
        return {**self.rule.state(), "last": self.last, "swung_up": self.swung_up}

    def restore(self, state: dict, timesteps: int) -> None:
        self.rule.restore(state)
        self.last, self.swung_up = field(state, "last", int), field(state, "swung_up", int, type(None))
        truncate_csv(self.path, timesteps)


class SensorEvaluation(Evaluation):
    """Evaluation on a fixed set of cylinders with the sensor: `env_kwargs` are AnalyticVectorEnv's
    (num_envs cylinders drawn from its ranges, noise, latency; with targets, each its start and
    target too, else the task's), reset with the same seed each time,
    so every evaluation plays the same cylinders and noise — held out from the lab set, which is
    drawn from another seed. One greedy episode of 2048 steps on all of them in one numpy call.
    The metrics are over the cylinders: the mean ISE, ITSE and torque variation, the worst settling
    time and error band; beats_paper is "every cylinder settled by 3 s" (the lab set's success), so best.zip is the
    policy with the least mean ISE among those that hold every cylinder."""

    SEED = 12345  # not the lab set's (mjcyl.lab.LAB.seed)

    def evaluate(self) -> dict:
        from mjcyl.metrics import episode_metrics
        from mjcyl.timing import CONTROL_DT
        from mjcyl.vec_env import AnalyticVectorEnv, play

        env = AnalyticVectorEnv(**self.env_kwargs)
        obs, info = env.reset(seed=self.SEED)
        plants = list(env.plants)  # this episode's cylinders (an env whose episode ends draws another)
        targets, starts = env.theta_refs.copy(), info["theta"].copy()  # and its targets and starts

        def act(obs: np.ndarray) -> np.ndarray:  # continuous: in τ_max, as the env takes them
            return policy_actions(self.model, obs).reshape(env.num_envs, -1)

        theta, tau, lengths = play(env, obs, info, act, env.episode_steps)
        each = [  # an episode whose contact broke is charged (mjcyl.metrics)
            episode_metrics(
                theta[: k + 1, i],
                tau[:k, i],
                targets[i],
                starts[i],
                CONTROL_DT,
                plants[i].tau_max,
                env.episode_steps,
            )
            for i, k in enumerate(lengths)
        ]
        settling = [m["settling_time"] for m in each]
        held = all(t is not None for t in settling)
        return {
            "ise": float(np.mean([m["ise"] for m in each])),
            "itse": float(np.mean([m["itse"] for m in each])),
            "settling_time": max(settling) if held else None,
            "error_band": max(m["error_band"] for m in each),
            "torque_variation": float(np.mean([m["torque_variation"] for m in each])),
            "beats_paper": bool(held and max(settling) <= 3.0),
        }

    def met(self) -> str:
        return f"held every one of the {self.env_kwargs['num_envs']} evaluation cylinders by 3 s"

    def lacks(self, best: dict) -> str:
        worst = "never" if best["settling_time"] is None else f"at {best['settling_time']:.2f} s"
        return f"not all {self.env_kwargs['num_envs']} evaluation cylinders settle by 3 s (the last: {worst})"


class Checkpoint(BaseCallback):
    """Every `freq` env steps: the model, its replay buffer and the other callbacks' state into a new
    folder ckpt-<steps>/, then `checkpoint.json` is renamed into place to point at it, then older
    folders go. A kill at any moment leaves the previous complete checkpoint; --resume loses at most
    one interval. `run` (the run's identity: its id, task, backend, seed, config and plant) is signed
    with the files and the step counts, so a checkpoint resumes only the run that wrote it."""

    def __init__(self, directory: Path, freq: int, parts: dict, run: dict) -> None:
        super().__init__()
        self.directory, self.freq, self.parts, self.run = directory, freq, parts, run
        self.last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.freq:
            self.last = self.num_timesteps
            self.save()
        return True

    def save(self, replay: bool = True) -> None:
        """Without `replay`, no replay buffer (ES's phase: the learner is done with it)."""
        folder = self.directory / f"ckpt-{self.num_timesteps:012d}"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            self.model.save(folder / "model.zip")
            if replay and isinstance(self.model, OffPolicyAlgorithm):  # PPO's rollout starts afresh
                self.model.save_replay_buffer(folder / "replay.pkl")
            for name, part in self.parts.items():  # plain arrays (np.load reads them without pickle)
                if hasattr(part, "arrays"):
                    np.savez(folder / f"{name}.npz", **part.arrays())
            state = {name: part.state() for name, part in self.parts.items()}
            state.update(folder=folder.name, timesteps=self.num_timesteps, checkpoint_last=self.last, run=self.run)
            state["signature"] = sign(_contents(folder), state)  # --resume unpickles the files only if it checks
            _write_json_atomic(self.directory / "checkpoint.json", state)
        except BaseException:  # a full disk, a kill: the previous checkpoint stays the one named, whole
            shutil.rmtree(folder, ignore_errors=True)
            raise
        for old in self.directory.glob("ckpt-*"):
            if old != folder:
                shutil.rmtree(old, ignore_errors=True)


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed; the message names the file and says what to do."""


class UntrustedFileError(ValueError):
    """A file that only unpickling can read, not known to be this user's own."""


MAX_INDEX_BYTES = 16 * 2**20  # checkpoint.json: a few kB of callback state; more is not one
# checkpoint.json's fields read before anything else, with their types
INDEX_FIELDS = {"folder": str, "timesteps": int, "checkpoint_last": int, "log": dict, "run": dict}


def read_checkpoint(directory: Path, trust: bool = False) -> dict | None:
    """The state of the newest complete checkpoint in `directory`, or None if it has none; the files'
    bytes in "files" (read once: what is checked is what is loaded), the folder in "folder". Its model
    and replay buffer can only be unpickled, so unless `trust` they must carry the signature that
    this user's mjcyl put on them, with checkpoint.json's claims, when it wrote them
    (mjcyl.files.sign): a checkpoint from elsewhere, or changed since, raises UntrustedFileError
    instead of running whatever it holds."""
    index = directory / "checkpoint.json"
    if not index.is_file():
        return None
    redo = "delete the run folder, or start a new run with another --out"
    with index.open("rb") as f:
        text = f.read(MAX_INDEX_BYTES + 1)
    try:
        state = json.loads(text) if len(text) <= MAX_INDEX_BYTES else None
    except (json.JSONDecodeError, UnicodeDecodeError):
        state = None
    if not isinstance(state, dict):
        raise CheckpointError(f"{str(index)!r} is not a checkpoint's index (not a JSON object); {redo}")
    folder = directory / Path(str(state.get("folder"))).name  # a name inside `directory`, nothing else
    contents = _contents(folder)
    claims = {key: value for key, value in state.items() if key != "signature"}
    if not trust and not signed(contents, claims, state.get("signature")):
        raise UntrustedFileError(
            f"the checkpoint in {str(folder)!r} was not written by mjcyl for this user, or was changed since "
            "(its signature does not check); --resume unpickles its model and replay buffer, which runs any "
            "code in them. If you trust whoever made it, pass --trust-checkpoint"
        )
    wrong = [key for key, kind in INDEX_FIELDS.items() if not _has(state, key, kind)]
    if wrong or "model.zip" not in contents or min(state["timesteps"], state["checkpoint_last"]) < 0:
        what = f"its fields {wrong} are missing or of the wrong type" if wrong else "no model.zip, or negative steps"
        raise CheckpointError(f"{str(index)!r} does not describe a checkpoint ({what}); {redo}")
    return {**state, "folder": folder, "files": contents}


def _has(state: dict, key: str, kind: type) -> bool:
    try:
        field(state, key, kind)
    except (KeyError, TypeError):
        return False
    return True


def _contents(folder: Path) -> dict[str, bytes]:
    """The bytes of every file in a checkpoint's folder, by name (none if it is not a folder)."""
    if not folder.is_dir():
        return {}
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def truncate_csv(path: Path, timesteps: int) -> None:
    """Drop the rows logged after a checkpoint at `timesteps` (and any row a kill cut short)."""
    if not path.is_file():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    column = rows[0].index("timesteps")
    kept = [rows[0]] + [r for r in rows[1:] if len(r) == len(rows[0]) and int(r[column]) <= timesteps]
    text = io.StringIO(newline="")
    csv.writer(text).writerows(kept)
    write_atomic(path, lambda f: f.write(text.getvalue().encode()))  # a kill now keeps the whole log


def _write_json_atomic(path: Path, data: dict) -> None:
    write_atomic(path, lambda f: f.write(json.dumps(data, indent=1).encode()))


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_ | int | np.integer):
        return str(int(value))
    return f"{value:.6g}"
