"""Training configurations as data: the paper's DQN exactly, `fast` (our default DQN), `robust`,
a `fast` config per continuous-action algorithm (`sac`, `td3`, `ppo`), TD3's for the tasks they
did not solve (`td3-latency`, `td3-swing`, `td3-es`), and `bench`, one policy for any cylinder,
sensor and target (experimental).

Each value says where it came from: "paper" (Section 4-5 of Marczewski et al.), "chosen" (the paper
is silent; our pick, with why), or "measured" (docs/training.md has the study behind it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from mjcyl.control.features import INPUTS
from mjcyl.control.shipped import ALGORITHMS
from mjcyl.lab import BENCH_RANGES, LAB, TARGETS


@dataclass(frozen=True)
class TrainConfig:
    name: str
    # -- environment ------------------------------------------------------------------------
    n_envs: int  # envs stepped together; SB3 counts train_freq and callbacks in calls of this vector
    reward: str  # the env's reward: "normalized" (eq. 2), "basic" (eq. 1) or "ise"
    reward_floor: float  # rewards below this are raised to it (in the env's reward units), then
    reward_scale: float  # multiplied by this before the replay buffer
    episode_steps: int  # training episode length (evaluation always plays the env's 2048)
    explore_fraction: float  # share of training episodes started anywhere in the task's region (else at θ0)
    explore_margin: float  # rad: that region is θ0…θ_ref widened by this on each side, |ω| to the task's speed scale
    # -- network -----------------------------------------------------------------------------
    net_arch: tuple[int, ...]  # hidden layers of the Q-network (ReLU)
    inputs: str  # what the network sees (mjcyl.control.features): "raw" observation, "scaled"
    # ((θ − θ_ref)/|θ_ref − θ0|, ω/ω_scale), or "switching": scaled plus the time-optimal switching function
    # -- the learner (SB3's arguments of these names; DQN's, and the off-policy SAC/TD3's) --------
    learning_rate: float  # Adam
    gamma: float  # discount
    batch_size: int  # transitions per gradient step (PPO: per minibatch)
    buffer_size: int  # replay buffer capacity (transitions; not PPO)
    learning_starts: int  # env steps of random play before the first update (not PPO)
    train_freq: int  # vector steps between updates (not PPO)
    gradient_steps: int  # gradient steps per update (not PPO)
    n_steps: int  # n-step returns (not PPO: its rollout is rollout_steps)
    target_update_interval: int  # env steps between target-network updates (DQN; SAC: gradient steps)
    tau: float  # target update: θ' ← τ θ + (1 − τ) θ' (1: hard copy; not PPO)
    # -- DQN's exploration: ε ← max(eps_min, eps_decay · ε) after each finished episode ------------
    eps_start: float
    eps_min: float
    eps_decay: float
    # -- budget, evaluation, checkpoints ------------------------------------------------------------
    timesteps: int  # env steps in all (all envs together)
    select: str  # what best.zip keeps: "reward" (best training episode, as the paper) or "metrics" (evaluation)
    eval_freq: int  # env steps between greedy evaluations from the task's start ("metrics" only)
    patience: int  # evaluations without a gain in the best ISE, once the paper is beaten, before stopping (-1: never)
    min_gain: float  # what counts as a gain for patience: the best ISE falls by more than this fraction of it
    # (hold_band, below: > 0 adds a hold within that many rad to "beats the paper", for best.zip and the stop)
    checkpoint_freq: int  # env steps between checkpoints (model + replay buffer) for --resume
    # -- robustness (defaults: the ideal plant and sensor, as before) --------------------------------
    # (name, low, high): plant values drawn uniformly per env at each training episode's start (SI)
    ranges: tuple[tuple[str, float, float], ...] = ()
    sensor_noise: tuple[float, float] = (0.0, 0.0)  # training sensor's (σθ rad, σω rad/s)
    latency: int = 0  # control steps the training sensor's reading lags
    previous_action: bool = False  # the last action's torque (in τ_max) as a fourth input
    latency_mix: bool = False  # each training episode's lag drawn from 0…latency steps, not always latency
    eval_cylinders: int = 0  # > 0: evaluate on that many cylinders drawn from `ranges` with the sensor
    noise_mix: bool = False  # each training episode's sensor noise: none or U(0, 1) x sensor_noise (vec_env)
    # -- a policy for any target (issue 31) ------------------------------------------------------------
    history: int = 0  # with inputs "bench": the policy sees the last that many angle readings and its torques
    targets: bool = False  # each training episode's start and target drawn as mjcyl.lab.TARGETS draws them
    # -- the algorithm: "dqn" (the three actions) or "sac", "td3", "ppo" (a torque in τ_max, Box(−1, 1)) --
    algo: str = "dqn"
    hold_band: float = 0.0  # rad: > 0, the criterion also wants the evaluation's error band within this
    hold_latency: int = 0  # > 0: ... and an episode with the sensor that many steps late to settle too
    action_penalty: float = 0.0  # reward −= this · |a_k − a_(k−1)| (actions in τ_max), in reward units
    ent_coef: str = "auto"  # SAC: the entropy weight, "auto" (learned), "auto_X" (learned from X) or X
    target_entropy: float = -1.0  # SAC: what "auto" steers the policy's entropy to (SB3: −dim(action))
    use_sde: bool = False  # SAC, PPO: state-dependent exploration noise (gSDE) instead of per step
    log_std_init: float = 0.0  # SAC (with gSDE), PPO: the exploration noise's initial log σ
    action_noise: float = 0.1  # TD3: σ of the Gaussian noise added to each action (in τ_max)
    policy_delay: int = 2  # TD3: critic updates per actor update
    # TD3's actor loss (mjcyl.training.td3): += saturation_penalty · mean ½ relu(|u| − 3)², u its pre-tanh
    saturation_penalty: float = 0.0  # output; with action_search K > 0, += search_weight · mean (a − a_best)²
    action_search: int = 0  # where the best of K evenly spaced torques has a higher Q1 than the actor's a
    search_weight: float = 1.0
    # TD3's second phase (mjcyl.training.es): evolution strategies on the actor, starting from best.zip
    es_directions: int = 0  # antithetic pairs of perturbations per generation; 0: no ES phase
    es_after: int = 0  # env steps TD3 trains on after its first evaluation that settles by the paper's time
    # (a config that draws its episodes: or when `timesteps` are spent)
    es_sigma: float = 0.003  # the perturbations' σ, in the weights' own units
    es_learning_rate: float = 3e-3  # Adam's step on the search gradient
    es_horizon: float = 2.0  # ES's episodes (from the task's start at rest) last this many paper's settling times
    es_hold_weight: float = 1.0  # the objective's hold hinge, per rad beyond HOLD after the paper's settling time
    es_smooth_weight: float = 0.0  # the objective's Σ (a_k − a_(k−1))² Δt term (actions in τ_max), per τ_max² s
    es_generations: int = 0  # at most this many generations
    es_eval_every: int = 5  # generations between the evaluations (best.zip and the stopping rule's)
    # a config that draws its episodes (ranges, noise, targets): ES plays each generation's policies all on the
    es_scenarios: int = 16  # same this many draws of them (new ones each generation), not on the task's start
    target_policy_noise: float = 0.2  # TD3: σ of the smoothing noise on the target action
    target_noise_clip: float = 0.5  # TD3: that noise's clip
    rollout_steps: int = 2048  # PPO: steps per env between updates (SB3's n_steps)
    n_epochs: int = 10  # PPO: passes over each rollout
    gae_lambda: float = 0.95  # PPO: GAE's λ
    clip_range: float = 0.2  # PPO: the policy ratio's clip

    def __post_init__(self) -> None:
        if self.inputs not in INPUTS:
            raise ValueError(f"unknown inputs {self.inputs!r}; valid: {list(INPUTS)}")
        if self.algo not in ALGORITHMS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {list(ALGORITHMS)}")
        if (self.saturation_penalty or self.action_search) and self.algo != "td3":
            raise ValueError("saturation_penalty and action_search are for td3 (its actor's loss)")
        if self.action_search == 1 or self.action_search < 0:
            raise ValueError(f"action_search: 0 (off) or at least 2 torques, got {self.action_search}")
        if self.es_directions and self.algo != "td3":
            raise ValueError("es_directions: ES polishes a TD3 actor")
        if self.es_directions and self.draws and self.es_scenarios < 1:
            raise ValueError("es_scenarios: ES plays a config that draws its episodes on >= 1 of those draws")
        if self.es_directions < 0 or (self.es_directions and (self.es_generations < 1 or self.es_eval_every < 1)):
            raise ValueError("es_directions: 0 (off) or >= 1, with es_generations and es_eval_every >= 1")
        if (self.inputs == "bench") != (self.history > 0):
            raise ValueError('inputs "bench" and history >= 2 go together (BenchInputs reads the history)')
        if self.targets and self.explore_fraction:
            raise ValueError("targets draw each episode's start: set explore_fraction=0")
        if self.action_penalty and self.algo == "dqn":
            raise ValueError("action_penalty is for the continuous algorithms (sac, td3, ppo)")

    @property
    def draws(self) -> bool:
        """Whether each training episode draws its cylinder, sensor noise or start and target."""
        return bool(self.ranges or any(self.sensor_noise) or self.targets)

    @property
    def es_at_budget(self) -> bool:
        """Whether ES also takes over when TD3's budget is spent: a config that draws its episodes, whose
        evaluations ask every held-out cylinder held at its drawn sensor (the bench pilot's never were)."""
        return bool(self.es_directions and self.draws)

    def env_kwargs(self) -> dict:
        """AnalyticVectorEnv's randomization, sensor and observation arguments for this config."""
        return {
            "ranges": {name: (low, high) for name, low, high in self.ranges},
            "sensor_noise": tuple(self.sensor_noise),
            "latency": self.latency,
            "previous_action": self.previous_action,
            "latency_mix": self.latency_mix,
            "noise_mix": self.noise_mix,
            "history": self.history,
            "targets": TARGETS if self.targets else None,
        }

    def replace(self, **changes) -> TrainConfig:
        return dataclasses.replace(self, **changes)

    def override(self, assignments: list[str]) -> TrainConfig:
        """This config with "name=value" strings applied (the CLI's --set), each value read as the
        type the field has here: "inputs=scaled", "gamma=0.995", "net_arch=64,64", "tau=1"."""
        changes: dict[str, object] = {}
        for item in assignments:
            name, sep, text = item.partition("=")
            if not sep or name not in self.__dataclass_fields__ or name == "name":
                valid = ", ".join(f for f in self.__dataclass_fields__ if f != "name")
                raise ValueError(f"--set wants NAME=VALUE with NAME one of: {valid}; got {item!r}")
            current = getattr(self, name)
            try:
                if isinstance(current, tuple) and current and isinstance(current[0], tuple):
                    raise ValueError  # ranges: not a flat list; set them in a config
                elif isinstance(current, tuple):
                    kind = type(current[0]) if current else int
                    changes[name] = tuple(kind(v) for v in text.split(","))
                elif isinstance(current, bool):
                    changes[name] = {"true": True, "false": False}[text.lower()]
                else:
                    changes[name] = type(current)(text)
            except (ValueError, KeyError):
                raise ValueError(f"--set {name}: {text!r} is not a {type(current).__name__}") from None
        return self.replace(**changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


PAPER = TrainConfig(
    name="paper",
    n_envs=1,  # paper: one simulation
    reward="normalized",  # paper: eq. 2
    reward_floor=-math.inf,  # paper: no clipping
    reward_scale=1.0,  # paper
    episode_steps=2048,  # paper: 2048 steps per episode
    explore_fraction=0.0,  # paper: every episode starts at the task's θ0
    explore_margin=0.0,
    net_arch=(64, 64, 64),  # paper: three hidden layers of 64, ReLU
    inputs="raw",  # paper: the observation as it is
    learning_rate=1e-3,  # paper: Adam, α = 0.001
    gamma=0.99,  # paper
    batch_size=1024,  # paper
    buffer_size=1_000_000,  # chosen (paper silent): half the run's 2.05 M transitions, SB3's default
    learning_starts=2048,  # chosen (paper silent): one episode of random play
    train_freq=10,  # paper: an update every 10th step
    gradient_steps=1,  # paper: one update
    n_steps=1,  # paper: one-step TD error
    target_update_interval=10_000,  # chosen (paper silent): SB3's default, about 5 episodes
    tau=1.0,  # paper: a target network copied periodically
    eps_start=1.0,  # paper: ε0 = 1.0
    eps_min=0.05,  # paper
    eps_decay=0.995,  # paper: per episode
    timesteps=1000 * 2048,  # paper: 1000 episodes
    select="reward",  # paper: the model with the highest average reward over a training episode
    eval_freq=0,
    patience=-1,  # paper: no early stopping
    min_gain=0.0,
    checkpoint_freq=50 * 2048,  # chosen: every 50 episodes (about a minute)
)

FAST = TrainConfig(
    name="fast",
    n_envs=16,  # measured: one numpy call steps them all; the gradient step is the cost, not the envs
    reward="normalized",  # paper: eq. 2 — its bands give holding the upright a large action gap, and a DP
    # on it (γ 0.99) is within 1-4 % of the least ISE on every task; "ise" has no gap near the target
    reward_floor=-10.0,  # measured: caps the penalties of fast, far states, which otherwise swamp the fit
    # of the Q-values that matter; a DP on the capped reward: ISE 0.865 on h2v, 0.851 uncapped
    reward_scale=0.1,  # measured: Q-values of order 1-20
    episode_steps=256,  # measured: short episodes from many starts; the time limit bootstraps
    explore_fraction=0.75,  # measured: exploring starts over the task's region are what finds the swing-up
    explore_margin=0.3,  # rad beyond θ0 and θ_ref: room for the back-swing
    net_arch=(256, 256),  # measured: 64 or 128 wide never held the upright with "scaled" inputs; 64 x 64
    # with "switching" met h2v once (seed 0), later and at ISE 0.976
    inputs="switching",  # measured: with "scaled" alone h2v braked late (settling 0.76-0.88 s, 0 of 5 seeds)
    learning_rate=2.5e-4,  # measured: 5e-4 settled too, at a higher ISE
    gamma=0.99,  # paper; measured: a DP with γ ≤ 0.95 prefers push-and-stall, γ 0.97 is 80 % off
    batch_size=256,  # measured: 512 no better
    buffer_size=500_000,  # chosen: the whole run at the default budget fits
    learning_starts=10_000,  # chosen: 40 vector steps of random play
    train_freq=1,  # chosen: one gradient step per vector step (16 transitions)
    gradient_steps=1,
    n_steps=3,  # measured: 1-step TD stalled; 3 found the swing-up in every run
    target_update_interval=2000,  # chosen: 125 gradient steps
    tau=1.0,  # measured: Polyak averaging (0.005) no better
    eps_start=1.0,
    eps_min=0.02,  # chosen: exploring starts explore, ε need not
    eps_decay=0.99,  # chosen: ε reaches 0.02 after about 390 episodes (100 k steps)
    timesteps=1_000_000,  # measured: about 5 minutes on one core
    select="metrics",  # the issue's: best.zip is the best evaluated policy
    eval_freq=5000,  # measured: an evaluation costs about 0.15 s; more of them pick a better best.zip
    patience=20,  # measured (scripts/stopping_rule.py, 20 runs): once the paper is beaten, stop after 100 k
    min_gain=0.01,  # steps in which the best ISE fell by no more than 1 %: every run ends within 3 x its time to
    # the criterion or 3 min, with the ISE of patience 40 / gain 0 (the rule before) but for v2v (1.030 vs 1.014 x DP)
    checkpoint_freq=100_000,  # chosen: about 30 s of training
)

ROBUST = FAST.replace(
    name="robust",
    # issue: domain randomization over the lab set's distribution (mjcyl.lab.LAB), its lag fixed
    ranges=(*LAB.ranges, ("actuator_lag", LAB.actuator_lag, LAB.actuator_lag)),
    sensor_noise=LAB.sensor_noise,  # issue: the lab's sensor, σθ 2 mrad and σω 0.05 rad/s
    latency=LAB.latency,  # issue: the lab sensor's one step
    previous_action=True,  # measured (study/progress.md): see there
    eval_cylinders=16,  # measured: best.zip on 16 held-out cylinders with the sensor, not the nominal one
)

# -- continuous torque: each algorithm's fast config (docs/training.md has the study behind them) ------
# Everything not named here is fast's: the reward and its floor and scale, 16 envs, exploring starts,
# 256-step episodes, 256 x 256 ReLU with the switching inputs, γ 0.99, batch 256, 3-step returns,
# evaluations every 5 k steps and the stopping rule. Their actions are a torque in τ_max.
SMOOTH_HOLD = 0.002  # rad: the continuous policies' goal for the hold's error band (issue 17)

SAC = FAST.replace(
    name="sac",
    algo="sac",
    hold_band=SMOOTH_HOLD,  # the goal: best.zip and the stop want the hold within it
    hold_latency=1,  # the goal: ... and one that still settles with the sensor a step late
    learning_rate=3e-4,  # measured: 1e-3 (RL Zoo's Pendulum) left the push-and-rock optimum sooner, held worse
    tau=0.005,  # chosen: SB3's Polyak averaging
    target_update_interval=1,  # chosen: SB3's, every gradient step
    ent_coef="auto_0.01",  # measured: SB3's α = 1 to start swamps rewards of 0.1 a step for ~200 k steps;
    # from 0.01, h2v's best ISE 1.17 x DP (1.37 x from 1); target entropies −4 and an action gain did worse
)

TD3 = FAST.replace(
    name="td3",
    algo="td3",
    hold_band=SMOOTH_HOLD,  # the goal: best.zip and the stop want the hold within it
    hold_latency=1,  # the goal: ... and one that still settles with the sensor a step late
    learning_rate=1e-3,  # chosen: SB3's; measured: 3e-4 and 1e-4 fell into h2v's push-and-rock optimum alike
    tau=0.005,  # chosen: SB3's
    action_noise=0.1,  # chosen: SB3's examples'; measured: 0.2 and 0.3 no better on h2v
)

TD3_LATENCY = TD3.replace(
    name="td3-latency",
    reward="graded",  # measured: eq. 2 pays alike anywhere within 20 mrad, and v2v's holds sat 7-15 mrad off
    latency=1,  # measured: trained on a perfect sensor the v2v hold drifts out one step late; always one
    latency_mix=True,  # step late it chatters; each episode 0 or 1 step late holds both
    action_penalty=0.3,  # measured: 0.1 never held one step late; 0.3 did (v2v, seed 0)
    # learning_rate stays td3's 1e-3; measured: with 3e-4, 2 of 5 v2v seeds met every goal, with 1e-3 5 of 5
)

TD3_SWING = TD3_LATENCY.replace(
    name="td3-swing",
    # measured (h2v, h2h): td3 and td3-latency never left the push-and-rock optimum (actor saturated, pre-
    saturation_penalty=1.0,  # activations 40-90); with this they left it in 145-255 k steps (seed 0)
    action_search=5,  # measured: with it h2v's best ISE 1.185 x DP-21 (1.31 x without), h2h's 1.047 x (1.071 x)
)

TD3_ES = TD3_SWING.replace(
    name="td3-es",
    # measured (h2v, h2h): td3-swing's swing-up, then ES on its actor (mjcyl.training.es; docs/training.md): td3-swing
    # alone plateaued at 1.16-1.22 x (h2v) and 1.05-1.12 x (h2h) the optimum's ISE
    es_directions=32,  # chosen: 65 policies a generation, 0.6 s (h2v) to 1.1 s (h2h) on one core
    es_after=0,  # chosen: ES from the first policy that settles by the paper's time
    es_sigma=0.003,  # chosen: a twentieth of the layers' initial weights (1/sqrt(256))
    es_learning_rate=3e-3,  # measured: h2v from 0.99 to 0.88 (lag 0) in 70 generations; 1e-3 took 200
    es_horizon=2.0,  # chosen: 1.36 s on h2v, 2.92 s on h2h: the swing-up and as long again of the hold
    # measured: 1 and 5 held h2v within 0.1-0.2 mrad (0, the ISE alone: 5.9 mrad) until issue 28's contact rule
    es_hold_weight=30.0,  # changed TD3's part; then 1 held seed 0 4.4 mrad off, 30 within 0.2 (docs/training.md)
    es_generations=450,  # measured: with 30, h2v's ISE still fell at 300 (1.051 x DP-21, the goal 1.05 x)
    es_eval_every=5,  # chosen: an evaluation (0.3 s with the one a step late) every ~8 s of ES
)

BENCH = TD3_SWING.replace(
    name="bench",
    # issue 31: one policy for any cylinder, sensor, start and target, from td3-swing (the graded reward, the
    # action penalty, the actor kept out of saturation and pulled to the critic's best torque). Experimental:
    # what each value buys is being measured (docs/bench-controller.md)
    inputs="bench",  # issue 31: a history of readings and actions (History-SAC's answer to latency)
    history=8,  # chosen: 80 ms, the 40 ms of the latest reading and as much again to difference over
    targets=True,  # issue 31: each episode's start and target drawn as mjcyl.lab.TARGETS draws them
    explore_fraction=0.0,  # the targets' draw is the exploring start
    ranges=BENCH_RANGES,  # issue 31: the lab's ranges, b, friction 0.5-1, actuator lag 0-10 ms
    sensor_noise=(2 * LAB.sensor_noise[0], 2 * LAB.sensor_noise[1]),  # issue 31: from perfect ...
    noise_mix=True,  # ... to twice the lab's, drawn per episode
    latency=4,  # issue 31: 0-4 steps late,
    latency_mix=True,  # drawn per episode
    episode_steps=512,  # chosen: a target a revolution away takes the oracle 1.4 s (nominal, 0 to 2π), then the hold
    eval_cylinders=16,  # as robust's: best.zip on 16 held-out cylinders with the sensor, and random targets
    # measured (scripts/bench_train.py --profile bench): each evaluation (16 episodes of 2048 steps) costs ~10 s,
    eval_freq=25_000,  # at fast's 5,000 the evaluations took 55 % of the training's time
    timesteps=800_000,  # measured: the pilot's TD3 phase, its best.zip at 771 k (then ES: 37 min for the 200 below)
    # ES on the drawn episodes with the torque's steps weighed (scripts/bench_polish.py's, which made the
    # shipped policy from the pilot): measured on 128 held-out draws, success 69.5 -> 87.5 %, std(Δτ)/τ_max
    es_directions=8,  # 0.214 -> 0.113; chosen: 17 policies a generation on 16 draws, for time
    es_horizon=1.5,  # chosen: 4.5 s, the 3 s of the lab set's success and as long again of the hold
    es_smooth_weight=20.0,  # measured: 5 reached 75.8 % and 0.187 at 20 generations, 20 82.0 % and 0.166
    es_generations=200,  # measured: the held-out figures still fell at 200, by ~0.01 of std(Δτ) a 50
    es_eval_every=10,  # chosen: an evaluation (16 held-out episodes of 2048 steps, ~10 s) every ~2 min of ES
)

PPO = FAST.replace(
    name="ppo",
    algo="ppo",
    hold_band=SMOOTH_HOLD,  # the goal: best.zip and the stop want the hold within it
    hold_latency=1,  # the goal: ... and one that still settles with the sensor a step late
    n_envs=64,  # chosen: the env is nearly free; PPO's batch is n_envs x rollout_steps
    net_arch=(64, 64),  # chosen: SB3's
    learning_rate=3e-4,  # chosen: SB3's
    batch_size=4096,  # chosen: minibatches of a 16 k rollout
    rollout_steps=256,  # chosen: one training episode per env per rollout
    log_std_init=-1.0,  # chosen: σ 0.37 τ_max to start
)

CONFIGS: dict[str, TrainConfig] = {
    c.name: c for c in (FAST, PAPER, ROBUST, SAC, TD3, TD3_LATENCY, TD3_SWING, TD3_ES, BENCH, PPO)
}


def get_config(name: str) -> TrainConfig:
    try:
        return CONFIGS[name]
    except KeyError:
        raise ValueError(f"unknown config {name!r}; valid: {sorted(CONFIGS)}") from None
