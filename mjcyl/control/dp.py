"""DP: the best controller possible for the env's three actions, by value iteration on a grid.

The state (θ, ω) lives on a regular grid; each action a ∈ {−τ_max, 0, +τ_max} moves every node by
the exact 10 ms zero-order-hold map of the analytic model (`EllipticCylinder.advance`, the same
integrator the analytic backend steps), and the landing point is spread over its four neighbours
by bilinear weights — one sparse matrix P_a per action, built once. Value iteration with the
paper's ISE as the cost,

    V ← min_a ( e(θ)² Δt + γ P_a V ),   e = θ − θ_ref,

is then three sparse products per sweep. The horizon is the episode's: starting from the terminal
cost V = e² Δt, N = 2048 sweeps give V_N, the least Σ_{n=0}^{N} e(n)² Δt over an episode — exactly
the ISE the metrics score. (Infinite-horizon value iteration does not converge here: a state the
grid clamps at its edge, in the well beyond the next upright, pays e² Δt forever.) The result is
the table Q_a = e² Δt + P_a V_{N−1}; the controller plays argmin_a of Q bilinearly interpolated at
the measured state, so it runs on either backend. V_N(θ0, 0) is the grid's estimate of the least
ISE from the start state.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import scipy.sparse

from analytic import EllipticCylinder
from mjcyl.files import cache_dir, write_atomic
from mjcyl.timing import EPISODE_STEPS

HORIZON = EPISODE_STEPS  # control steps: the env's episode
GRID = (801, 401)  # default nodes in θ and ω: scripts/dp_convergence.py shows doubling changes ISE < 1 %
CACHE_VERSION = 2  # bump when anything changes what a cached table contains
ACTIONS = (-1.0, 0.0, 1.0)  # torque per action, in τ_max: the env's actions 0, 1, 2


@dataclass(frozen=True)
class Grid:
    """A regular grid: n_theta nodes on [theta_lo, theta_hi] [rad], n_omega on [-omega_max, omega_max] [rad/s]."""

    theta_lo: float
    theta_hi: float
    n_theta: int
    omega_max: float
    n_omega: int

    @property
    def theta(self) -> np.ndarray:
        return np.linspace(self.theta_lo, self.theta_hi, self.n_theta)

    @property
    def omega(self) -> np.ndarray:
        return np.linspace(-self.omega_max, self.omega_max, self.n_omega)


def default_grid(
    cylinder: EllipticCylinder, tau_max: float, theta0: float, theta_ref: float, shape: tuple[int, int] = GRID
) -> Grid:
    """The region an optimal episode can use, no more (resolution is what the DP's accuracy costs):
    θ from a quarter turn plus 0.3 rad below to the same beyond the span θ0…θ_ref — past the next
    upright on each side, where the grid's clamped edge only ever traps losing states; |ω| up to the
    speed at rest height with the energy of an upright plus π/2 rad of full torque."""
    margin = 0.5 * math.pi + 0.3
    lo, hi = min(theta0, theta_ref) - margin, max(theta0, theta_ref) + margin
    return Grid(lo, hi, shape[0], speed_scale(cylinder, tau_max), shape[1])


def speed_scale(cylinder: EllipticCylinder, tau_max: float) -> float:
    """|ω| [rad/s] at rest height with the energy of an upright plus π/2 rad of full torque: about the
    fastest an episode of any task gets."""
    surplus = cylinder.potential_energy(math.pi / 2) - cylinder.potential_energy(0.0) + tau_max * math.pi / 2
    return math.sqrt(2.0 * surplus / cylinder.inertia(0.0))


@dataclass
class DPSolution:
    """The Q table (3, n_theta, n_omega) [rad² s] on `grid`, and how the solve went: the sweeps
    (the horizon), how many nodes changed their greedy action over the last 64 sweeps, the wall time."""

    q: np.ndarray
    grid: Grid
    theta_ref: float
    sweeps: int
    changed: int
    seconds: float

    def value(self, theta: float, omega: float) -> float:
        """V(θ, ω) = min_a Q_a: the grid's estimate of the least ISE from (θ, ω)."""
        return float(np.min(_interpolate(self.q, self.grid, theta, omega)))


def transition_matrices(
    cylinder: EllipticCylinder, tau_max: float, grid: Grid, dt: float = 0.01, substeps: int = 10
) -> list[scipy.sparse.csr_matrix]:
    """P_a for each action: row i holds the bilinear weights of where node i lands after dt."""
    theta, omega = np.meshgrid(grid.theta, grid.omega, indexing="ij")
    theta, omega = theta.ravel(), omega.ravel()
    rows = np.repeat(np.arange(theta.size), 4)
    matrices = []
    for level in ACTIONS:
        t1, w1, _ = cylinder.advance(theta, omega, 0.0, level * tau_max, dt, substeps)
        index, weight = _bilinear(grid, t1, w1)
        matrices.append(
            scipy.sparse.csr_matrix((weight.ravel(), (rows, index.ravel())), shape=(theta.size, theta.size))
        )
    return matrices


def solve(
    cylinder: EllipticCylinder,
    tau_max: float,
    theta_ref: float,
    grid: Grid,
    dt: float = 0.01,
    substeps: int = 10,
    horizon: int = HORIZON,
    progress: bool = True,
) -> DPSolution:
    """`horizon` sweeps of value iteration from the terminal cost (see the module docstring)."""
    start = time.perf_counter()
    # One stacked float32 matrix: a sweep is a single sparse product (memory-bound, so half the bytes).
    stacked = scipy.sparse.vstack(transition_matrices(cylinder, tau_max, grid, dt, substeps), format="csr")
    stacked = stacked.astype(np.float32)
    theta = np.repeat(grid.theta, grid.n_omega)
    cost = ((theta - theta_ref) ** 2 * dt).astype(np.float32)
    value = cost.copy()
    policy = np.zeros(cost.size, dtype=np.int8)
    changed = cost.size
    from tqdm.auto import tqdm

    with tqdm(total=horizon, desc=f"DP {grid.n_theta}x{grid.n_omega}", unit="sweep", disable=not progress) as bar:
        for sweep in range(1, horizon + 1):
            ahead = (stacked @ value).reshape(len(ACTIONS), -1)  # P_a V for each action
            value = np.minimum(np.minimum(ahead[0], ahead[1]), ahead[2])  # the stage cost is the same for all a
            value += cost
            if sweep % 64 == 0 or sweep == horizon:  # argmin is as dear as the product: check rarely
                greedy = ahead.argmin(axis=0).astype(np.int8)
                changed, policy = int(np.count_nonzero(greedy != policy)), greedy
                bar.set_postfix(changed=changed, refresh=False)
            bar.update()
    q = (ahead + cost).reshape(len(ACTIONS), grid.n_theta, grid.n_omega)
    return DPSolution(q, grid, float(theta_ref), horizon, changed, time.perf_counter() - start)


class DPController:
    """Plays argmin_a Q_a(θ, ω), Q bilinearly interpolated (the state is clamped into the grid)."""

    action_type = "discrete"

    def __init__(self, solution: DPSolution) -> None:
        self.solution = solution

    def reset(self) -> None:
        pass

    def __call__(self, theta: float, omega: float) -> int:
        return int(np.argmin(_interpolate(self.solution.q, self.solution.grid, theta, omega)))


# -- the cache: one npz per cylinder, torque limit, target, grid and solver version ---------------
def cached_solve(
    cylinder: EllipticCylinder,
    tau_max: float,
    theta0: float,
    theta_ref: float,
    shape: tuple[int, int] = GRID,
    dt: float = 0.01,
    substeps: int = 10,
    horizon: int = HORIZON,
    progress: bool = True,
    directory: Path | None = None,
) -> DPSolution:
    """The solution from the cache if there, else solved and stored (atomically)."""
    grid = default_grid(cylinder, tau_max, theta0, theta_ref, shape)
    key = {
        "version": CACHE_VERSION,
        "mass": cylinder.mass,
        "a": cylinder.a,
        "b": cylinder.b,
        "g": cylinder.g,
        "tau_max": tau_max,
        "theta_ref": theta_ref,
        "grid": asdict(grid),
        "dt": dt,
        "substeps": substeps,
        "horizon": horizon,
    }
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    path = (directory or cache_dir()) / "dp" / f"dp-{digest}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as data:  # a cache may come from elsewhere: no pickles
            meta = json.loads(str(data["meta"]))
            return DPSolution(data["q"], grid, theta_ref, meta["sweeps"], meta["changed"], meta["seconds"])
    solution = solve(cylinder, tau_max, theta_ref, grid, dt, substeps, horizon, progress)
    meta = json.dumps({**key, "sweeps": solution.sweeps, "changed": solution.changed, "seconds": solution.seconds})
    write_atomic(path, lambda f: np.savez_compressed(f, q=solution.q, meta=np.array(meta)))
    return solution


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


def _interpolate(q: np.ndarray, grid: Grid, theta: float, omega: float) -> np.ndarray:
    index, weight = _bilinear(grid, np.array([theta]), np.array([omega]))
    flat = q.reshape(q.shape[0], -1)
    return flat[:, index[0]] @ weight[0]
