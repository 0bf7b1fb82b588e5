"""Cross-validate the MuJoCo contact model against the Linden ODE, over parameters and options.

For each cylinder (m, a, b) and MuJoCo option set it measures, against a DOP853 solution of the
paper's equation (rtol 1e-12, torque held per 10 ms):
  rock    max |Δθ| over 1 s of free rocking from 0.1 … 1.2 rad
  torque  max |Δθ| over 1 s under a constant ±τ_max (until θ̇ passes 0.6 × the hop speed)
  bang    max |Δθ| over 1 s of random bang-bang from rest at 0 (0.3 s from near upright)
  slip    max |x − ∫h dθ| over those runs;  dz  max |z − h(θ)|
  f0, fπ  small-oscillation frequency about θ = 0 and π vs √(V''/J)
  period  rocking period vs the analytic backend's, amplitudes 0.2 … 1.2 rad
  hold    static holding torque vs τ_p(θ) at θ = 0.3, 0.8, 1.3
  drift   max |E − E0| / (E0 − V(0)) over 20 s of free rocking from 0.8 rad
  steps/s control steps per second of the MuJoCo backend (nstep substeps per 10 ms)

    python scripts/validate_models.py            # the full table (a few minutes)
    python scripts/validate_models.py --quick    # defaults and the timestep sweep only
Writes validation/table.md, validation/table.json and plots in validation/ (see --out).
The realism terms (losses, lag, field, contact forces, hop and slip) are cross-validated by
scripts/validate_realism.py, into the same folder.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from analytic import EllipticCylinder, Plant
from mjcyl.backends import MujocoBackend
from mjcyl.model import ContactOptions

DT = 0.01
LIMITS = {
    "rock": 1e-3,
    "torque": 1e-3,
    "bang": 1e-3,
    "slip": 1e-4,
    "dz": 2e-5,
    "f0": 5e-3,
    "fpi": 5e-3,
    "period": 5e-3,
    "hold": 1e-2,
    "drift": 1e-2,
}


def hop_speed(cyl: EllipticCylinder) -> float:
    """√(g a/(a² − b²)): rolling over the top faster than this, the normal force m (g + h''θ̇²)
    vanishes and the real body hops, which the no-slip model cannot describe."""
    return math.sqrt(cyl.g * cyl.a / (cyl.a**2 - cyl.b**2)) if cyl.a > cyl.b else math.inf


def reference(cyl: EllipticCylinder, theta0: float, torques) -> np.ndarray:
    """[θ, θ̇] after each control step, DOP853 at rtol 1e-12 (the paper's equation, held torque)."""
    y, out = np.array([theta0, 0.0, 0.0]), []
    for tau in torques:
        sol = solve_ivp(
            lambda _t, s, tau=tau: cyl._rates(s[0], s[1], tau), (0, DT), y, method="DOP853", rtol=1e-12, atol=1e-14
        )
        y = sol.y[:, -1]
        out.append(y[:2])
    return np.array(out)


def run(backend: MujocoBackend, theta0: float, torques) -> tuple[np.ndarray, float, float]:
    """θ per control step, and the worst slip and |z − h| along the way."""
    backend.reset(theta0, 0.0)
    cyl, out, slip, dz = backend.plant.cylinder, [], 0.0, 0.0
    for tau in torques:
        backend.step((tau,))
        out.append(backend.theta)
        slip = max(slip, abs(backend.diagnostics()["slip"]))
        dz = max(dz, abs(backend.z - cyl.center_height(backend.theta)))
    return np.array(out), slip, dz


def period(t: np.ndarray, theta: np.ndarray, center: float) -> float:
    e = theta - center
    i = np.nonzero((e[:-1] < 0) & (e[1:] >= 0))[0]
    tc = t[i] - e[i] * (t[i + 1] - t[i]) / (e[i + 1] - e[i])
    return float(np.mean(np.diff(tc)))


def free_period(step, reset, theta_of, amplitude: float, center: float, seconds: float) -> float:
    reset(center + amplitude)
    thetas = []
    for _ in range(round(seconds / DT)):
        step()
        thetas.append(theta_of())
    return period(DT * np.arange(1, len(thetas) + 1), np.array(thetas), center)


@dataclass
class Row:
    m: float
    a: float
    b: float
    options: str
    rock: float = 0.0
    torque: float = 0.0
    bang: float = 0.0
    slip: float = 0.0
    dz: float = 0.0
    f0: float = 0.0
    fpi: float = 0.0
    period: float = 0.0
    hold: float = 0.0
    drift: float = 0.0
    steps_per_s: float = 0.0

    def passes(self) -> bool:
        return all(getattr(self, k) <= v for k, v in LIMITS.items())


def measure(m: float, a: float, b: float, label: str, opts: ContactOptions, quick: bool) -> Row:
    cyl = EllipticCylinder(m, a, b)
    be = MujocoBackend(Plant(m, a, b), DT, opts)
    row = Row(m, a, b, label)
    n1 = 100
    slip = dz = 0.0
    # free rocking, constant torque, random bang-bang
    for theta0 in (0.1, 0.4, 0.8, 1.2) if not quick else (0.4, 1.2):
        got, s, z = run(be, theta0, np.zeros(n1))
        row.rock = max(row.rock, np.abs(got - reference(cyl, theta0, np.zeros(n1))[:, 0]).max())
        slip, dz = max(slip, s), max(dz, z)
    # (a held torque can roll the body over the top ever faster, until it hops: see hop_speed;
    # so each run is compared up to 1 s or until the reference passes 0.6 × that speed)
    for theta0, tau in ((0.0, 1e-3), (0.0, -1e-3), (math.pi, 1e-3)):
        want = reference(cyl, theta0, np.full(n1, tau))
        n = int(np.cumprod(np.abs(want[:, 1]) < 0.6 * hop_speed(cyl)).sum())
        got, s, z = run(be, theta0, np.full(n, tau))
        row.torque = max(row.torque, np.abs(got - want[:n, 0]).max())
        slip, dz = max(slip, s), max(dz, z)
    rng = np.random.default_rng(0)
    for theta0, n in ((0.0, n1), (0.0, n1), (math.pi / 2 - 0.01, 30), (math.pi / 2 + 0.01, 30)):
        torques = rng.choice([-1e-3, 0.0, 1e-3], n)
        got, s, z = run(be, theta0, torques)
        row.bang = max(row.bang, np.abs(got - reference(cyl, theta0, torques)[:, 0]).max())
        slip, dz = max(slip, s), max(dz, z)
    row.slip, row.dz = slip, dz
    # small-oscillation frequency vs the closed form √(V''/J)
    closed = math.sqrt(m * cyl.g * (a * a - b * b) / b / cyl.inertia(0.0))

    def mj_period(amplitude, center, seconds):
        return free_period(
            lambda: be.step((0.0,)), lambda th: be.reset(th, 0.0), lambda: be.theta, amplitude, center, seconds
        )

    row.f0 = abs(2 * math.pi / mj_period(0.005, 0.0, 3.0) / closed - 1)
    row.fpi = abs(2 * math.pi / mj_period(0.005, math.pi, 3.0) / closed - 1)
    # rocking period vs amplitude, against the analytic model

    def an_period(amplitude):
        state = {}

        def reset(th):
            state.update(th=th, om=0.0, x=0.0)

        def step():
            state["th"], state["om"], state["x"] = cyl.advance(state["th"], state["om"], state["x"], 0.0)

        return free_period(step, reset, lambda: state["th"], amplitude, 0.0, 3.0)

    for amp in (0.2, 0.6, 1.0, 1.2) if not quick else (0.6, 1.2):
        row.period = max(row.period, abs(mj_period(amp, 0.0, 3.0) / an_period(amp) - 1))
    # static holding torque: from rest, θ̈ is affine in τ; find the τ that makes it zero
    strong = MujocoBackend(Plant(m, a, b, tau_max=1e-2), DT, opts)
    for theta in (0.3, 0.8, 1.3):
        acc = []
        for tau in (0.0, 2e-3):
            strong.reset(theta, 0.0)
            strong.step((tau,))
            acc.append(2 * (strong.theta - theta) / DT**2)
        hold = -acc[0] * 2e-3 / (acc[1] - acc[0])
        row.hold = max(row.hold, abs(hold / cyl.potential_torque(theta) - 1))
    # energy drift over 20 s
    be.reset(0.8, 0.0)
    e0, swing, worst = cyl.energy(0.8, 0.0), cyl.energy(0.8, 0.0) - cyl.potential_energy(0.0), 0.0
    t0 = time.perf_counter()
    for _ in range(2000):
        be.step((0.0,))
        worst = max(worst, abs(cyl.energy(be.theta, be.omega) - e0))
    row.steps_per_s = 2000 / (time.perf_counter() - t0)
    row.drift = worst / swing
    return row


def option_sets(quick: bool) -> dict[str, ContactOptions]:
    sets = {}
    for dt in (1e-3, 5e-4, 2e-4, 1e-4):
        for integ in ("implicitfast", "RK4"):
            sets[f"dt={dt:g} {integ}"] = ContactOptions(timestep=dt, integrator=integ, solref=(2 * dt, 1.0))
    if quick:
        return sets
    base = dict(timestep=1e-4, integrator="implicitfast", solref=(2e-4, 1.0))
    sets["dt=0.0001 solref tc 1e-3"] = ContactOptions(**{**base, "solref": (1e-3, 1.0)})
    sets["dt=0.0001 plane default solref"] = None  # filled below: softness mixed from the plane
    sets["dt=0.0001 solimp 0.9/0.95"] = ContactOptions(**base, solimp=(0.9, 0.95, 0.001, 0.5, 2))
    sets["dt=0.0001 elliptic impratio 10"] = ContactOptions(**base, cone="elliptic", impratio=10)
    sets["dt=0.0001 noslip 10"] = ContactOptions(**base, noslip_iterations=10)
    sets["dt=0.0001 friction 0.5"] = ContactOptions(**base, friction=0.5)
    sets["dt=0.0001 Euler"] = ContactOptions(**{**base, "integrator": "Euler"})
    sets.pop("dt=0.0001 plane default solref")
    return sets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="default cylinder only, timestep sweep")
    parser.add_argument("--out", default="validation", help="output folder (default validation/)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    defaults = ContactOptions()  # the values in models/ellipse.xml
    jobs = [((0.020, 0.034, 0.026), "model defaults", defaults)]
    jobs += [((0.020, 0.034, 0.026), k, v) for k, v in option_sets(args.quick).items()]
    if not args.quick:
        for m in (0.015, 0.025):
            jobs.append(((m, 0.034, 0.026), "model defaults", defaults))
        for a in (0.028, 0.030, 0.032, 0.036):
            jobs.append(((0.020, a, 0.026), "model defaults", defaults))
    cols = ["rock", "torque", "bang", "slip", "dz", "f0", "fpi", "period", "hold", "drift"]
    header = f"| m [g] | a [mm] | options | {' | '.join(cols)} | steps/s | all pass |"
    print(header)
    lines = [header, "|" + "---|" * (len(cols) + 5)]
    print(lines[1])
    for (m, a, b), label, opts in jobs:
        row = measure(m, a, b, label, opts, args.quick)
        rows.append(row)
        line = (
            f"| {1e3 * m:.0f} | {1e3 * a:.0f} | {label} | "
            + " | ".join(f"{getattr(row, c):.1e}" for c in cols)
            + f" | {row.steps_per_s:.0f} | {'yes' if row.passes() else 'no'} |"
        )
        print(line, flush=True)
        lines.append(line)
    limits = "limits: " + ", ".join(f"{k} ≤ {v:g}" for k, v in LIMITS.items())
    print(limits)
    (out / "table.md").write_text("\n".join([*lines, "", limits, ""]))
    (out / "table.json").write_text(json.dumps([asdict(r) for r in rows], indent=1))
    plot(rows, out)
    print(f"wrote {out}/table.md, table.json, timestep.png")


def plot(rows: list[Row], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweep = [r for r in rows if r.options.startswith("dt=") and r.options.split()[1] in ("implicitfast", "RK4")]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for integ, marker in (("implicitfast", "o"), ("RK4", "s")):
        rs = [r for r in sweep if r.options.endswith(integ)]
        dts = [float(r.options.split()[0][3:]) for r in rs]
        for key, ax in (("rock", axes[0]), ("bang", axes[0]), ("slip", axes[1]), ("drift", axes[1])):
            ax.loglog(dts, [getattr(r, key) for r in rs], marker=marker, label=f"{key} ({integ})")
        axes[2].loglog(dts, [r.steps_per_s for r in rs], marker=marker, label=integ)
    axes[0].axhline(1e-3, color="k", ls="--", lw=0.8)
    axes[1].axhline(1e-4, color="k", ls="--", lw=0.8)
    axes[2].axhline(1e4, color="k", ls="--", lw=0.8)
    axes[0].set(xlabel="timestep [s]", ylabel="max |Δθ| over 1 s [rad]", title="angle error vs DOP853")
    axes[1].set(xlabel="timestep [s]", ylabel="slip [m] / relative drift", title="slip and 20 s energy drift")
    axes[2].set(xlabel="timestep [s]", ylabel="control steps / s", title="MuJoCo backend speed")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "timestep.png", dpi=120)


if __name__ == "__main__":
    main()
