"""DP: the best controller possible for the env's three actions (or L torque levels), by value
iteration on a grid.

The state (θ, ω) lives on a regular grid; each action a ∈ {−τ_max, 0, +τ_max} (with `levels` L: the
L torques evenly spaced on [−τ_max, τ_max], what a finer actuator could give) moves every node by
the exact 10 ms zero-order-hold map of the analytic model (`Plant.advance`, the same
integrator the analytic backend steps), and the landing point is spread over its four neighbours
by bilinear weights — one sparse matrix P_a per action, built once. Value iteration with the
paper's ISE as the cost,

    V ← min_a ( e(θ)² Δt + γ P_a V ),   e = θ − θ_ref,

is then one sparse product per action and sweep. The horizon is the episode's: starting from the terminal
cost V = e² Δt, N = 2048 sweeps give V_N, the least Σ_{n=0}^{N} e(n)² Δt over an episode — exactly
the ISE the metrics score. (Infinite-horizon value iteration does not converge here: a state the
grid clamps at its edge, in the well beyond the next upright, pays e² Δt forever.) The result is
the table Q_a = e² Δt + P_a V_{N−1}; the controller plays argmin_a of Q bilinearly interpolated at
the measured state, so it runs on either backend. V_N(θ0, 0) is the grid's estimate of the least
ISE from the start state.

Every plant the env takes is solved from its own analytic model (`Plant.advance`): losses and field
actuation only change the map. Actuator lag adds a state, the actuator's torque q at the start of a
step, which the controller knows from its own commands (q ← u + (q − u) e^(−Δt/T), exact for the
plant); the DP grids it on `n_act` nodes over [−τ_max, τ_max] and interpolates linearly in q (its
next value depends on q and the action alone, so each (action, q node) is one bilinear P in (θ, ω)
applied to a mix of two q slices of V). With a field and lag the actuator state is a vector: not
solved (a ValueError says so).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import scipy.sparse

from analytic import Plant
from mjcyl.control.base import Controller, Reading, full_state
from mjcyl.files import cache_dir, locked, no_constant, read_npz, write_atomic
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT, EPISODE_STEPS

HORIZON = EPISODE_STEPS  # control steps: the env's episode
GRID = (801, 401)  # default nodes in θ and ω: scripts/dp_convergence.py shows doubling changes ISE < 1 %
LAG_NODES = 5  # nodes of the actuator's torque with lag: 9 changed h2v's ISE by 1e-5 (docs/controllers.md)
CACHE_VERSION = 3  # bump when anything changes what a cached table contains
ACTIONS = (-1.0, 0.0, 1.0)  # torque per action, in τ_max: the env's actions 0, 1, 2


def torque_levels(levels: int) -> tuple[float, ...]:
    """`levels` torques evenly spaced on [−1, 1] (in τ_max): odd and ≥ 3, so that 0 is one of them;
    3 gives ACTIONS, the env's discrete actions."""
    if not (isinstance(levels, int) and levels >= 3 and levels % 2 == 1):
        raise ValueError(f"levels must be an odd integer >= 3 (3: the env's three actions), got {levels!r}")
    half = levels // 2
    return tuple(k / half for k in range(-half, half + 1))


@dataclass(frozen=True)
class Grid:
    """A regular grid: n_theta nodes on [theta_lo, theta_hi] [rad], n_omega on [-omega_max, omega_max] [rad/s]."""

    theta_lo: float
    theta_hi: float
    n_theta: int
    omega_max: float
    n_omega: int
    act_max: float = 0.0  # N m: with lag, the actuator's torque spans [-act_max, act_max] ...
    n_act: int = 1  # ... on n_act nodes (1: no lag axis)

    @property
    def act(self) -> np.ndarray:
        return np.linspace(-self.act_max, self.act_max, self.n_act) if self.n_act > 1 else np.zeros(1)

    @property
    def theta(self) -> np.ndarray:
        return np.linspace(self.theta_lo, self.theta_hi, self.n_theta)

    @property
    def omega(self) -> np.ndarray:
        return np.linspace(-self.omega_max, self.omega_max, self.n_omega)


def default_grid(plant: Plant, theta0: float, theta_ref: float, shape: tuple[int, ...] = GRID) -> Grid:
    """The region an optimal episode can use, no more (resolution is what the DP's accuracy costs):
    θ from a quarter turn plus 0.3 rad below to the same beyond the span θ0…θ_ref — past the next
    upright on each side, where the grid's clamped edge only ever traps losing states; |ω| up to the
    speed at rest height with the energy of an upright plus π/2 rad of full torque; with lag, the
    actuator's torque on shape[2] (default LAG_NODES) nodes over ±τ_max."""
    margin = 0.5 * math.pi + 0.3
    lo, hi = min(theta0, theta_ref) - margin, max(theta0, theta_ref) + margin
    grid = Grid(lo, hi, shape[0], plant.cylinder.speed_scale(plant.tau_max), shape[1])
    if plant.tau_rate_max:
        raise ValueError("the DP does not model a slew limit (tau_rate_max): solve it for the plant without one")
    if plant.actuator_lag == 0.0:
        return grid
    if plant.actuation != "torque":
        raise ValueError("the DP solves actuator lag with a torque source only (a lagged field is a vector state)")
    n_act = shape[2] if len(shape) > 2 else LAG_NODES
    return dataclasses.replace(grid, act_max=plant.tau_max, n_act=n_act)


@dataclass
class DPSolution:
    """The Q table (L, n_theta, n_omega[, n_act]) [rad² s] on `grid`, one entry per torque level
    (`levels`, in τ_max), and how the solve went: the sweeps (the horizon), how many nodes changed
    their greedy action over the last 64 sweeps, the wall time."""

    q: np.ndarray
    grid: Grid
    theta_ref: float
    sweeps: int
    changed: int
    seconds: float
    levels: tuple[float, ...] = ACTIONS

    def value(self, theta: float, omega: float, act: float = 0.0) -> float:
        """V(θ, ω[, q]) = min_a Q_a: the grid's estimate of the least ISE from there."""
        return float(np.min(_interpolate(self.q, self.grid, theta, omega, act)))


def transition_matrices(
    plant: Plant,
    grid: Grid,
    dt: float = CONTROL_DT,
    substeps: int = ANALYTIC_SUBSTEPS,
    levels: tuple[float, ...] = ACTIONS,
) -> list[list[scipy.sparse.csr_matrix]]:
    """P[a][j] for each torque level a and actuator node j: row i holds the bilinear weights of where
    the (θ, ω) node i lands after dt with the actuator starting at grid.act[j]."""
    if len(levels) != len(ACTIONS) and plant.actuation != "torque":
        raise ValueError("torque levels other than the three actions need a torque source (a field's are angles)")
    theta, omega = np.meshgrid(grid.theta, grid.omega, indexing="ij")
    theta, omega = theta.ravel(), omega.ravel()
    rows = np.repeat(np.arange(theta.size), 4)
    matrices = []
    for level in levels:
        command = plant.discrete_command(level, theta)
        per_act = []
        for q in grid.act:
            state = (np.full_like(theta, q),) if grid.n_act > 1 else None
            t1, w1, _, _ = plant.advance(theta, omega, 0.0, command, state, dt, substeps)
            index, weight = _bilinear(grid, np.asarray(t1), np.asarray(w1))  # arrays already: arrays in, out
            per_act.append(
                scipy.sparse.csr_matrix((weight.ravel(), (rows, index.ravel())), shape=(theta.size, theta.size))
            )
        matrices.append(per_act)
    return matrices


def actuator_weights(
    plant: Plant, grid: Grid, dt: float = CONTROL_DT, levels: tuple[float, ...] = ACTIONS
) -> list[list[tuple[int, int, float]]]:
    """For each torque level and actuator node j, where the actuator's torque is at the next step, as
    the two nodes around it and the weight of the first: (j0, j1, w0)."""
    if grid.n_act == 1:
        return [[(0, 0, 1.0)] for _ in levels]
    decay = math.exp(-dt / plant.actuator_lag)
    out = []
    for level in levels:
        u = level * plant.tau_max
        row = []
        for q in grid.act:
            f = (u + (q - u) * decay + grid.act_max) / (2 * grid.act_max) * (grid.n_act - 1)
            j0 = min(math.floor(f), grid.n_act - 2)
            row.append((j0, j0 + 1, 1.0 - (f - j0)))
        out.append(row)
    return out


def solve(
    plant: Plant,
    theta_ref: float,
    grid: Grid,
    dt: float = CONTROL_DT,
    substeps: int = ANALYTIC_SUBSTEPS,
    horizon: int = HORIZON,
    progress: bool = True,
    levels: int = len(ACTIONS),
) -> DPSolution:
    """`horizon` sweeps of value iteration from the terminal cost (see the module docstring), over
    `levels` torques evenly spaced on [−τ_max, τ_max]."""
    from tqdm.auto import tqdm

    start = time.perf_counter()
    torques = torque_levels(levels)
    matrices = transition_matrices(plant, grid, dt, substeps, torques)
    mixes = actuator_weights(plant, grid, dt, torques)
    n_act = grid.n_act
    theta = np.repeat(grid.theta, grid.n_omega)
    cost = ((theta - theta_ref) ** 2 * dt).astype(np.float32)
    if n_act == 1:
        # One stacked float32 matrix: a sweep is a single sparse product (memory-bound, so half the bytes).
        stacked = scipy.sparse.vstack([m[0] for m in matrices], format="csr").astype(np.float32)
        ahead_of = lambda v: (stacked @ v[:, 0]).reshape(levels, -1, 1)  # noqa: E731
    else:
        flat = [[m.astype(np.float32) for m in per_act] for per_act in matrices]

        def ahead_of(v: np.ndarray) -> np.ndarray:
            out = np.empty((levels, v.shape[0], n_act), dtype=np.float32)
            for a, (per_act, mix) in enumerate(zip(flat, mixes, strict=True)):
                for j, (p, (j0, j1, w0)) in enumerate(zip(per_act, mix, strict=True)):
                    out[a, :, j] = p @ (w0 * v[:, j0] + (1.0 - w0) * v[:, j1])
            return out

    cost = np.repeat(cost[:, None], n_act, axis=1)
    value = cost.copy()
    policy = np.zeros(cost.shape, dtype=np.int8)
    changed = cost.size
    with tqdm(
        total=horizon,
        desc=f"DP {grid.n_theta}x{grid.n_omega}" + (f"x{n_act}" if n_act > 1 else "") + f", {levels} levels",
        unit="sweep",
        disable=not progress,
    ) as bar:
        for sweep in range(1, horizon + 1):
            ahead = ahead_of(value)  # P_a V for each action
            value = ahead.min(axis=0)  # the stage cost is the same for all a
            value += cost
            if sweep % 64 == 0 or sweep == horizon:  # argmin is as dear as the product: check rarely
                greedy = ahead.argmin(axis=0).astype(np.int8)
                changed, policy = int(np.count_nonzero(greedy != policy)), greedy
                bar.set_postfix(changed=changed, refresh=False)
            bar.update()
    shape = (levels, grid.n_theta, grid.n_omega) + ((n_act,) if n_act > 1 else ())
    q = (ahead + cost).reshape(shape)
    return DPSolution(q, grid, float(theta_ref), horizon, changed, time.perf_counter() - start, torques)


class DPController(Controller):
    """Plays argmin_a Q_a(θ, ω[, q]), Q interpolated (the state is clamped into the grid): the env's
    discrete action, or with `continuous` (needed for more than three levels) that level's torque
    [N m] at the plant's τ_max. With lag it follows the actuator's torque q from its own commands, as
    the plant's model says."""

    def __init__(
        self, solution: DPSolution, plant: Plant | None = None, dt: float = CONTROL_DT, continuous: bool = False
    ) -> None:
        self.solution = solution
        if len(solution.levels) != len(ACTIONS) and not continuous:
            raise ValueError(f"a DP of {len(solution.levels)} torque levels plays continuous torques, not 3 actions")
        lagged = solution.grid.n_act > 1
        if (lagged or continuous) and plant is None:
            raise ValueError("a DP with actuator lag or continuous torques needs the plant (its τ_max)")
        self.action_type = "continuous" if continuous else "discrete"
        # lagged implies plant is not None (raised above); the test says so to the type checker
        self.decay = math.exp(-dt / plant.actuator_lag) if lagged and plant is not None else 0.0
        self.tau_max = plant.tau_max if plant is not None else 0.0
        self.reset()

    def reset(self) -> None:
        self.applied = 0.0  # the actuator's torque, followed from the commands (lag only)

    def act(self, reading: Reading) -> int | float:
        theta, omega = full_state(reading, "the DP")
        q = _interpolate(self.solution.q, self.solution.grid, theta, omega, self.applied)
        action = int(np.argmin(q))
        u = self.solution.levels[action] * self.tau_max
        self.applied = u + (self.applied - u) * self.decay
        return u if self.action_type == "continuous" else action


# -- the cache: one npz per cylinder, torque limit, target, grid and solver version ---------------
# A cache may come from elsewhere (copied, synced, half written by a full disk): a table is used only
# if it is exactly what this request would solve, else it is solved again and stored over it.
META_MAX = 1 << 16  # bytes of the meta JSON as stored (4 per character): a few kB in practice


def cached_solve(
    plant: Plant,
    theta0: float,
    theta_ref: float,
    shape: tuple[int, ...] = GRID,
    dt: float = CONTROL_DT,
    substeps: int = ANALYTIC_SUBSTEPS,
    horizon: int = HORIZON,
    progress: bool = True,
    directory: Path | None = None,
    levels: int = len(ACTIONS),
) -> DPSolution:
    """The solution from the cache if there and whole, else solved and stored (atomically); a table
    there that is not this request's (see _read_table) is solved again, with a warning naming it.
    Processes that ask for the same table at once: one solves it, the others wait and read it."""
    grid = default_grid(plant, theta0, theta_ref, shape)
    key = {
        "version": CACHE_VERSION,
        "plant": plant.to_dict(),
        "theta_ref": theta_ref,
        "grid": asdict(grid),
        "dt": dt,
        "substeps": substeps,
        "horizon": horizon,
    }
    if levels != len(ACTIONS):
        key["levels"] = levels  # only then: the three actions' tables keep their names
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    path = (directory or cache_dir()) / "dp" / f"dp-{digest}.npz"
    solution = _stored(path, key, grid, levels, warn=True)  # without the lock: a cache it cannot write is read
    if solution is None:
        with locked(path):  # one process solves it, the others wait for it
            solution = _stored(path, key, grid, levels, warn=False)  # solved by another while this one waited
            if solution is None:
                solution = solve(plant, theta_ref, grid, dt, substeps, horizon, progress, levels)
                record = {**key, "sweeps": solution.sweeps, "changed": solution.changed, "seconds": solution.seconds}
                meta = np.array(json.dumps(record))
                write_atomic(path, lambda f: np.savez_compressed(f, q=solution.q, meta=meta))
    return solution


def _stored(path: Path, key: dict, grid: Grid, levels: int, warn: bool) -> DPSolution | None:
    """The table at `path` if it is there and is this request's; else None, and (`warn`) a warning
    naming a table there that is not (see _read_table)."""
    if not path.is_file():
        return None
    try:
        q, meta = _read_table(path, key, table_shape(grid, levels))
    except ValueError as error:
        if warn:
            why = f"DP cache {str(path)!r} is not this table ({error}): solved again and stored over it"
            warnings.warn(why, stacklevel=3)
        return None
    torques = torque_levels(levels)
    return DPSolution(q, grid, key["theta_ref"], meta["sweeps"], meta["changed"], meta["seconds"], torques)


def table_shape(grid: Grid, levels: int) -> tuple[int, ...]:
    """The shape of solve()'s Q table: (levels, n_theta, n_omega[, n_act])."""
    return (levels, grid.n_theta, grid.n_omega) + ((grid.n_act,) if grid.n_act > 1 else ())


def _read_table(path: Path, key: dict, shape: tuple[int, ...]) -> tuple[np.ndarray, dict]:
    """The cached Q table and its meta, if the file is the table `key` asks for: meta equal to the
    key (JSON-normalised), Q float of `shape`, all finite. ValueError saying what is wrong otherwise."""
    arrays = read_npz(path, {"q": (shape, "f", 8), "meta": ((), "U", META_MAX)})
    try:
        meta = json.loads(str(arrays["meta"]), parse_constant=no_constant)
    except ValueError as error:
        raise ValueError(f"its meta is not JSON: {error}") from None
    if not isinstance(meta, dict):
        raise ValueError("its meta is not a JSON object")
    stored = {k: v for k, v in meta.items() if k not in ("sweeps", "changed", "seconds")}
    wanted = json.loads(json.dumps(key))
    if stored != wanted:
        differ = sorted(k for k in wanted.keys() | stored.keys() if stored.get(k) != wanted.get(k))
        raise ValueError(f"its meta is another table's: {', '.join(differ)} differ")
    q = arrays["q"]
    if q.dtype not in (np.float32, np.float64):  # solve() gives float32; float16 would round the costs
        raise ValueError(f"its Q table is {q.dtype}, not float32")
    if not (_is_int(meta.get("sweeps")) and meta["sweeps"] == key["horizon"]):
        raise ValueError(f"its meta says {meta.get('sweeps')!r} sweeps, not the horizon {key['horizon']}")
    if not (_is_int(meta.get("changed")) and 0 <= meta["changed"] <= q.size):
        raise ValueError(f"its meta's changed count {meta.get('changed')!r} is not a count of nodes")
    seconds = meta.get("seconds")
    if not (isinstance(seconds, (int, float)) and not isinstance(seconds, bool) and 0 <= seconds < math.inf):
        raise ValueError(f"its meta's seconds {seconds!r} is not a duration")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"its Q table holds {np.count_nonzero(~np.isfinite(q))} NaN or infinite values")
    return q, meta


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# -- grid helpers -------------------------------------------------------------------------------
def _bilinear(grid: Grid, theta: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat node indices (n, 4) and bilinear weights (n, 4) of points, clamped into the grid."""
    ft = (np.clip(theta, grid.theta_lo, grid.theta_hi) - grid.theta_lo) / (grid.theta_hi - grid.theta_lo)
    fw = (np.clip(omega, -grid.omega_max, grid.omega_max) + grid.omega_max) / (2 * grid.omega_max)
    ft, fw = ft * (grid.n_theta - 1), fw * (grid.n_omega - 1)
    i = np.minimum(np.floor(ft).astype(np.int64), grid.n_theta - 2)
    j = np.minimum(np.floor(fw).astype(np.int64), grid.n_omega - 2)
    u, v = ft - i, fw - j
    base = i * grid.n_omega + j
    index = np.stack([base, base + 1, base + grid.n_omega, base + grid.n_omega + 1], axis=-1)
    weight = np.stack([(1 - u) * (1 - v), (1 - u) * v, u * (1 - v), u * v], axis=-1)
    return index, weight


def _interpolate(q: np.ndarray, grid: Grid, theta: float, omega: float, act: float = 0.0) -> np.ndarray:
    index, weight = _bilinear(grid, np.array([theta]), np.array([omega]))
    if grid.n_act == 1:
        flat: np.ndarray = q.reshape(q.shape[0], -1)
        return flat[:, index[0]] @ weight[0]
    f = (min(max(act, -grid.act_max), grid.act_max) + grid.act_max) / (2 * grid.act_max) * (grid.n_act - 1)
    j0 = min(math.floor(f), grid.n_act - 2)
    flat = q.reshape(q.shape[0], -1, grid.n_act)
    mixed = flat[:, :, j0] * (1.0 - (f - j0)) + flat[:, :, j0 + 1] * (f - j0)
    return mixed[:, index[0]] @ weight[0]
