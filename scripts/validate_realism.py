"""Cross-validate the realism terms: both backends against DOP853 solutions of the same equations.

For each term at a realistic value (the others ideal) it measures, and draws in one figure:
  viscous    max |Δθ| over 1 s (MuJoCo) / 2 s (analytic) of random bang-bang, c = 3e-5 N m s/rad
  lag        the same with T = 5 ms and 20 ms, and the applied torque against its closed form
  field      the same with the discrete field actions (magnet at 0.4 rad); statics: the angle a held
             field keeps, against the root of τ_max sin(ψ − θ − φ_m) = τ_p(θ), over ψ
  rolling    free rocking from 0.8 rad with μ_r = 1e-4, 3e-4, 1e-3 m: the turning angles and the time
             to rest against an event-driven stick-slip solution
  forces     N and F over 1 s of random bang-bang against m (g + z̈), m ẍ of the rolling model
  hop, slip  the first control step each backend calls airborne / slipping, over the top at 0.9, 1.0,
             1.1 × √(g a/(a² − b²)) and under random bang-bang with μ = 0.2 and 0.3

    python scripts/validate_realism.py [--out validation]

Writes OUT/realism.md, realism.json and realism.png (about a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from analytic import Plant
from mjcyl.env import EllipticCylinderEnv

DT = 0.01
BACKENDS = ("analytic", "mujoco")


def episode(backend: str, plant: Plant, actions, theta0: float = 0.0, omega0: float = 0.0, continuous=False):
    env = EllipticCylinderEnv(task="h2v", backend=backend, plant=plant, episode_steps=len(actions),
                              action_type="continuous" if continuous else "discrete", action_units="si")  # fmt: skip
    env.reset(options={"theta0": theta0, "omega0": omega0})
    infos = []
    for a in actions:
        _, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32) if continuous else int(a))
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def reference(plant: Plant, actions, theta0: float = 0.0, omega0: float = 0.0) -> np.ndarray:
    """[θ, θ̇, q...] after each step: the Linden equation with −c θ̇ and the actuator's state as ODE
    states (T q̇ = u − q), DOP853 at rtol 1e-12; discrete actions as the env maps them."""
    cyl, n = plant.cylinder, plant.actuator_size
    y = np.array([theta0, omega0] + [0.0] * n)

    def rhs(_t, s, u):
        q = s[2:] if plant.actuator_lag else u
        tau = plant.applied_torque(s[0], tuple(q)) - plant.viscous * s[1]
        dq = (np.asarray(u) - q) / plant.actuator_lag if plant.actuator_lag else []
        return [s[1], float(cyl.acceleration(s[0], s[1], tau)), *dq]

    out = []
    for a in actions:
        level = int(a) - 1
        if plant.actuation == "torque":
            u = (level * plant.tau_max,)
        else:
            u = (0.0, 0.0) if level == 0 else plant.field_toward(y[0] + plant.magnet_angle + level * math.pi / 2)
        start = y if plant.actuator_lag else y[:2]
        sol = solve_ivp(rhs, (0, DT), start, method="DOP853", rtol=1e-12, atol=1e-14, args=(u,))
        y = sol.y[:, -1] if plant.actuator_lag else np.concatenate([sol.y[:, -1], u])
        out.append(y.copy())
    return np.array(out)


def trajectories(results: dict, figures: dict) -> None:
    rng = np.random.default_rng(11)
    cases = {
        "viscous 3e-5": Plant(viscous=3e-5),
        "lag 5 ms": Plant(actuator_lag=5e-3),
        "lag 20 ms": Plant(actuator_lag=20e-3),
        "field, magnet 0.4": Plant(actuation="field", magnet_angle=0.4),
        "field + lag 5 ms": Plant(actuation="field", magnet_angle=0.4, actuator_lag=5e-3),
    }
    for label, plant in cases.items():
        actions = rng.integers(0, 3, 200)
        want = reference(plant, actions)
        ideal = reference(Plant(), actions)
        row = {"effect": float(np.abs(want[:, 0] - ideal[:, 0])[:100].max())}
        for backend in BACKENDS:
            steps = 200 if backend == "analytic" else 100
            infos = episode(backend, plant, actions[:steps])
            theta = np.array([i["theta"] for i in infos])
            row[backend] = float(np.abs(theta - want[:steps, 0]).max())
            if plant.actuator_lag:
                applied = np.array([i["tau_applied"] for i in infos])
                torque = np.array([plant.applied_torque(w[0], tuple(w[2:])) for w in want[:steps]])
                row[f"{backend} torque"] = float(np.abs(applied - torque).max())
            figures.setdefault(label, {})[backend] = theta
        figures[label]["reference"] = want[:, 0]
        results[label] = row


def statics(results: dict, figures: dict) -> None:
    magnet, rows = 0.3, []
    for psi in np.linspace(0.4, 1.8, 8):
        plant = Plant(actuation="field", magnet_angle=magnet, viscous=2e-4)
        cyl = plant.cylinder

        def balance(theta, psi=psi, cyl=cyl):
            return 1e-3 * math.sin(psi - theta - magnet) - cyl.potential_torque(theta)

        want = brentq(balance, -0.5, psi - magnet)
        got = {b: episode(b, plant, [psi] * 500, continuous=True)[-1]["theta"] for b in BACKENDS}
        rows.append((psi, want, got["analytic"], got["mujoco"]))
    rows = np.array(rows)
    results["field statics"] = {b: float(np.abs(rows[:, 2 + k] / rows[:, 1] - 1).max()) for k, b in enumerate(BACKENDS)}
    figures["statics"] = rows


def rocking_reference(mu_r: float, theta0: float = 0.8, t_end: float = 40.0):
    """Turning angles and the time to rest of free rocking with −μ_r N sgn θ̇: each swing to its
    stop (an event at θ̇ = 0), sticking there if |τ_p| ≤ μ_r m g."""
    p = Plant(rolling_resistance=mu_r)
    cyl, m, g = p.cylinder, p.mass, p.g

    def accel(theta, omega, s):
        eps = 1e-4
        h = cyl.center_height
        h1 = (h(theta + eps) - h(theta - eps)) / (2 * eps)
        h2 = (h(theta + eps) - 2 * h(theta) + h(theta - eps)) / eps**2
        drive = -cyl.potential_torque(theta) - cyl.fictitious_torque(theta, omega) - mu_r * m * s * (g + h2 * omega**2)
        return drive / (cyl.inertia(theta) + mu_r * m * s * h1)

    theta, t, turns = theta0, 0.0, []
    while t < t_end and abs(cyl.potential_torque(theta)) > mu_r * m * g:
        s = -math.copysign(1.0, cyl.potential_torque(theta))

        def stop(_t, y):
            return y[1]

        stop.terminal, stop.direction = True, -s
        sol = solve_ivp(lambda _t, y, s=s: [y[1], accel(y[0], y[1], s)], (0, t_end), [theta, 0.0],
                        method="DOP853", rtol=1e-11, atol=1e-13, events=stop, first_step=1e-6)  # fmt: skip
        theta, t = float(sol.y_events[0][0][0]), t + float(sol.t_events[0][0])
        turns.append(theta)
    return np.array(turns), t


def rolling(results: dict, figures: dict) -> None:
    for mu_r in (1e-4, 3e-4, 1e-3):
        turns, rest = rocking_reference(mu_r)
        row = {"rest_reference_s": rest, "half_swings": int(np.count_nonzero(np.abs(turns) > 0.01))}
        plant = Plant(rolling_resistance=mu_r)
        for backend in BACKENDS:
            infos = episode(backend, plant, [1] * (round(rest / DT) + 200), 0.8)
            theta = np.array([0.8] + [i["theta"] for i in infos])
            omega = np.array([0.0] + [i["omega"] for i in infos])
            got = []
            for k in range(1, len(theta) - 1):
                if abs(theta[k]) >= abs(theta[k - 1]) and abs(theta[k]) > abs(theta[k + 1]) and abs(theta[k]) > 1e-3:
                    y0, y1, y2 = theta[k - 1 : k + 2]
                    got.append(y1 - (y2 - y0) ** 2 / (8 * (y2 - 2 * y1 + y0)))
            n = min(6, row["half_swings"], len(got))
            moving = np.flatnonzero(np.abs(omega) >= 1e-3)
            row[f"{backend} amplitude"] = float(np.max(np.abs(np.abs(got[:n]) / np.abs(turns[:n]) - 1)))
            row[f"{backend} rest"] = float(((moving[-1] + 1) * DT) / rest - 1)
            figures.setdefault(f"rolling {mu_r:g}", {})[backend] = theta
        figures[f"rolling {mu_r:g}"]["turns"] = turns
        results[f"rolling resistance {mu_r:g} m"] = row


def forces(results: dict, figures: dict) -> None:
    rng = np.random.default_rng(3)
    actions = rng.integers(0, 3, 100)
    plant = Plant()
    want = reference(plant, actions)
    mg = plant.mass * plant.g
    ref_forces = np.array(
        [plant.contact_forces(w[0], w[1], ((a - 1) * 1e-3,)) for w, a in zip(want, actions, strict=True)]
    )
    row = {}
    for backend in BACKENDS:
        infos = episode(backend, plant, actions)
        got = np.array([(i["normal_force"], i["friction_force"]) for i in infos])
        row[f"{backend} N"] = float(np.abs(got[:, 0] - ref_forces[:, 0]).max() / mg)
        row[f"{backend} F"] = float(np.abs(got[:, 1] - ref_forces[:, 1]).max() / mg)
        figures.setdefault("forces", {})[backend] = got / mg
    figures["forces"]["reference"] = ref_forces / mg
    results["contact forces (/ m g)"] = row


def onsets(results: dict) -> None:
    cyl = Plant().cylinder
    hop = math.sqrt(cyl.g * cyl.a / (cyl.a**2 - cyl.b**2))
    theta0 = math.pi / 2 - 0.8
    for fraction in (0.9, 1.0, 1.1):
        omega0 = math.sqrt(
            2 * (cyl.energy(math.pi / 2, fraction * hop) - cyl.potential_energy(theta0)) / cyl.inertia(theta0)
        )
        row = {}
        for backend in BACKENDS:
            labels = [i["contact"] for i in episode(backend, Plant(), [1] * 8, theta0, omega0)]
            row[backend] = next((f"{c} at step {k}" for k, c in enumerate(labels) if c != "rolling"), "rolling")
        results[f"over the top at {fraction:g} x the hop speed"] = row
    rng = np.random.default_rng(0)
    for mu in (0.2, 0.3):
        actions = np.where(rng.random(200) < 0.5, 0, 2)
        row = {}
        for backend in BACKENDS:
            labels = [i["contact"] for i in episode(backend, Plant(friction=mu), actions)]
            row[backend] = next((f"{c} at step {k}" for k, c in enumerate(labels) if c != "rolling"), "rolling")
        results[f"random bang-bang, friction {mu:g}"] = row


def plot(figures: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    t = DT * np.arange(1, 201)
    ax = axes[0, 0]
    for label in ("viscous 3e-5", "lag 20 ms", "field + lag 5 ms"):
        f = figures[label]
        ax.plot(t, f["reference"], lw=2.5, alpha=0.35, label=f"{label}: reference")
        ax.plot(t[: len(f["analytic"])], f["analytic"], lw=1, label="analytic")
        ax.plot(t[: len(f["mujoco"])], f["mujoco"], "--", lw=1, label="MuJoCo")
    ax.set(xlabel="t [s]", ylabel="θ [rad]", title="random bang-bang: viscous, lag, field")
    ax.legend(fontsize=6)
    ax = axes[0, 1]
    s = figures["statics"]
    ax.plot(s[:, 0], s[:, 1], "k-", lw=3, alpha=0.3, label="root of τ_max sin(ψ − θ − φ_m) = τ_p(θ)")
    ax.plot(s[:, 0], s[:, 2], "o", label="analytic, settled")
    ax.plot(s[:, 0], s[:, 3], "x", label="MuJoCo, settled")
    ax.set(xlabel="field angle ψ [rad]", ylabel="θ at rest [rad]", title="field statics (φ_m = 0.3 rad)")
    ax.legend(fontsize=7)
    ax = axes[0, 2]
    for key in ("rolling 0.0003", "rolling 0.001"):
        f = figures[key]
        tt = DT * np.arange(len(f["analytic"]))
        ax.plot(tt, f["analytic"], lw=1, label=f"{key} m: analytic")
        ax.plot(DT * np.arange(len(f["mujoco"])), f["mujoco"], "--", lw=1, label="MuJoCo")
        ax.axhline(f["turns"][-1], color="k", lw=0.5)
    ax.set(xlabel="t [s]", ylabel="θ [rad]", title="free rocking with rolling resistance (lines: reference rest)")
    ax.legend(fontsize=7)
    f = figures["forces"]
    t1 = DT * np.arange(1, len(f["reference"]) + 1)
    for col, ax, name in ((0, axes[1, 0], "N / m g"), (1, axes[1, 1], "F / m g")):
        ax.plot(t1, f["reference"][:, col], lw=3, alpha=0.35, label="rolling model, DOP853")
        ax.plot(t1, f["analytic"][:, col], lw=1, label="analytic")
        ax.plot(t1, f["mujoco"][:, col], "--", lw=1, label="MuJoCo (its contact force)")
        ax.set(xlabel="t [s]", ylabel=name, title=f"contact force under random bang-bang: {name}")
        ax.legend(fontsize=7)
    ax = axes[1, 2]
    for key in ("viscous 3e-5", "lag 5 ms", "field, magnet 0.4"):
        f = figures[key]
        for backend, style in (("analytic", "-"), ("mujoco", "--")):
            n = len(f[backend])
            ax.semilogy(t[:n], np.abs(f[backend] - f["reference"][:n]) + 1e-16, style, lw=1, label=f"{key}, {backend}")
    ax.axhline(1e-3, color="k", lw=0.5)
    ax.axhline(1e-6, color="k", lw=0.5)
    ax.set(xlabel="t [s]", ylabel="|θ − θ_ref| [rad]", title="angle error against DOP853 (limits 1e-6, 1e-3)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "realism.png", dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="validation", help="output folder (default validation/)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results: dict = {}
    figures: dict = {}
    for part in (trajectories, statics, rolling, forces):
        part(results, figures)
        print(f"{part.__name__}: done ({time.perf_counter() - start:.0f} s)", flush=True)
    onsets(results)
    lines = ["| case | measured |", "|---|---|"]
    for case, row in results.items():
        text = ", ".join(f"{k} {v:.2e}" if isinstance(v, float) else f"{k}: {v}" for k, v in row.items())
        lines.append(f"| {case} | {text} |")
    text = "\n".join(lines)
    print(text)
    (out / "realism.md").write_text(text + "\n")
    (out / "realism.json").write_text(json.dumps(results, indent=1))
    plot(figures, out)
    print(f"wrote {out}/realism.md, realism.json, realism.png in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
