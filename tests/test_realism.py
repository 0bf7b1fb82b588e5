"""The realism terms on both backends against the independent reference (tests/reference.py):
viscous damping, actuator lag, field actuation, rolling resistance, contact forces, hop and slip."""

import math
import re

import numpy as np
import pytest
import reference as ref
from scipy.optimize import brentq

from analytic import Plant
from mjcyl.env import EllipticCylinderEnv

M, A, B = 0.020, 0.034, 0.026
LIMIT = {"analytic": (200, 1e-6), "mujoco": (100, 1e-3)}  # steps compared (2 s, 1 s) and the θ error allowed


def run(env, actions, theta0=0.0, omega0=0.0):
    """Infos after each step of the actions from (θ0, ω0)."""
    env.reset(options={"theta0": theta0, "omega0": omega0})
    infos = []
    for action in actions:
        *_, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


TERMS = {
    "viscous": ({"viscous": 3e-5}, {"c": 3e-5}),
    "lag 5 ms": ({"actuator_lag": 5e-3}, {"lag": 5e-3}),
    "lag 20 ms + viscous": ({"actuator_lag": 20e-3, "viscous": 1e-5}, {"lag": 20e-3, "c": 1e-5}),
    "field": ({"actuation": "field", "magnet_angle": 0.4}, {"actuation": "field", "magnet": 0.4}),
    "field + lag": (
        {"actuation": "field", "magnet_angle": -0.3, "actuator_lag": 5e-3},
        {"actuation": "field", "magnet": -0.3, "lag": 5e-3},
    ),
}


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("term", list(TERMS))
def test_trajectories_match_the_reference(term, backend):
    plant_args, ref_args = TERMS[term]
    steps, limit = LIMIT[backend]
    rng = np.random.default_rng(7)
    env = EllipticCylinderEnv(task="h2v", backend=backend, **plant_args)
    for start in ((0.0, 0.0), (0.0, -3.0)):  # from the bottom, where the ideal MuJoCo model holds to 1e-3 rad
        actions = rng.integers(0, 3, steps)
        got = np.array([i["theta"] for i in run(env, actions, *start)])
        want = ref.solve_plant(*start, actions - 1, **ref_args)[:, 0]
        if "field" not in term:  # a discrete field is re-aimed every step: close to a torque source by design
            effect = np.abs(want - ref.solve_plant(*start, actions - 1)[:, 0]).max()
            assert effect > 5 * limit  # the term moves θ far more than the error allowed
        assert np.abs(got - want).max() < limit, (term, backend, start)


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_slew_limited_torque_matches_the_reference_ramp(backend):
    """tau_rate_max: the applied torque ramps toward each command at that rate (both backends
    against tests/reference.py's piecewise solve), never faster."""
    rate, (steps, limit) = 0.05, LIMIT[backend]  # N m/s: a full swing of ±1e-3 N m takes 4 steps
    env = EllipticCylinderEnv(
        task="h2v", backend=backend, action_type="continuous", action_units="si", tau_rate_max=rate
    )
    torques = np.random.default_rng(4).choice([-1e-3, -3e-4, 0.0, 6e-4, 1e-3], steps).astype(np.float32)
    infos = run(env, [np.array([u]) for u in torques])
    commanded = np.clip(torques.astype(float), -1e-3, 1e-3)  # float32's 1e-3 is a hair above: saturated
    want = ref.solve_slewed(0.0, 0.0, commanded, rate)
    applied = np.array([i["tau_applied"] for i in infos])
    assert np.abs(np.array([i["theta"] for i in infos]) - want[:, 0]).max() < limit
    np.testing.assert_allclose(applied, want[:, 3], rtol=0, atol=1e-12)
    assert np.abs(np.diff(np.concatenate([[0.0], applied]))).max() <= rate * 0.01 * (1 + 1e-9)
    unlimited = ref.solve_plant(0.0, 0.0, commanded / 1e-3)[:, 0]
    assert np.abs(want[:, 0] - unlimited).max() > 5 * limit  # the limit moves θ far more than the error allowed


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_continuous_field_angle_and_applied_torque(backend):
    plant = Plant(actuation="field", magnet_angle=0.4, actuator_lag=5e-3)
    env = EllipticCylinderEnv(task="h2v", backend=backend, plant=plant, action_type="continuous", action_units="si")
    assert env.action_space.low[0] == pytest.approx(-math.pi) and env.action_space.high[0] == pytest.approx(math.pi)
    env.reset()
    rng = np.random.default_rng(1)
    y = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(60):
        psi = rng.uniform(-math.pi, math.pi)
        *_, info = env.step(np.array([psi], dtype=np.float32))
        u = (math.cos(float(np.float32(psi))), -math.sin(float(np.float32(psi))))
        sol = ref.solve_ivp(
            ref.plant_rhs,
            (0, 0.01),
            y,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            args=(u, M, A, B, 0.0, 5e-3, 1e-3, "field", 0.4),
        )
        y = sol.y[:, -1]
        tau = ref._torque(y[0], y[3:], 1e-3, "field", 0.4)
        assert info["tau_applied"] == pytest.approx(tau, abs=2e-6 if backend == "mujoco" else 1e-9)
    assert info["theta"] == pytest.approx(y[0], abs=1e-3 if backend == "mujoco" else 1e-6)
    assert abs(y[0] - ref.solve_plant(0.0, 0.0, [0] * 60)[-1, 0]) > 0.1  # the field moved it


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_held_field_holds_the_angle_where_its_torque_meets_gravity(backend):
    """Statics: the cylinder comes to rest where τ_max sin(ψ − θ − φ_m) = τ_p(θ) (solved here by brentq)."""
    magnet, psi = 0.3, 1.2
    env = EllipticCylinderEnv(
        task="h2v",
        backend=backend,
        actuation="field",
        magnet_angle=magnet,
        viscous=2e-4,
        action_type="continuous",
        action_units="si",
    )

    def balance(theta):
        return 1e-3 * math.sin(psi - theta - magnet) - tau_p(theta)

    def tau_p(theta):
        alpha, beta = A * math.sin(theta), B * math.cos(theta)
        return M * ref.G * (A / B - B / A) * alpha * beta / math.hypot(alpha, beta)

    want = brentq(balance, 0.0, psi - magnet)
    infos = run(env, [np.array([psi], dtype=np.float32)] * 600)
    assert abs(infos[-1]["omega"]) < 1e-4
    assert infos[-1]["theta"] == pytest.approx(want, rel=1e-2)


@pytest.mark.parametrize("mu_r", [3e-4, 1e-3])
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_rolling_resistance_swings_and_time_to_rest(backend, mu_r):
    turns, rest = ref.free_rocking_with_rolling_resistance(0.8, mu_r)
    env = EllipticCylinderEnv(
        task="h2v", backend=backend, rolling_resistance=mu_r, episode_steps=round(rest / 0.01) + 200
    )
    infos = run(env, [1] * env.episode_steps, 0.8)
    theta = np.array([0.8] + [i["theta"] for i in infos])
    omega = np.array([0.0] + [i["omega"] for i in infos])
    # turning points: the parabola through the three samples around each sign change of θ̇
    got = []
    for k in range(1, len(theta) - 1):
        if abs(theta[k]) >= abs(theta[k - 1]) and abs(theta[k]) > abs(theta[k + 1]) and abs(theta[k]) > 1e-3:
            y0, y1, y2 = theta[k - 1 : k + 2]
            got.append(y1 - (y2 - y0) ** 2 / (8 * (y2 - 2 * y1 + y0)))
    n = min(6, np.count_nonzero(np.abs(turns) > 0.01))  # the swings, not a last twitch of 0.5 mrad
    np.testing.assert_allclose(np.abs(got[:n]), np.abs(turns[:n]), rtol=2e-2)
    moving = np.flatnonzero(np.abs(omega) >= 1e-3)
    assert (moving[-1] + 1) * 0.01 == pytest.approx(rest, rel=5e-2)
    assert abs(theta[-1] - ref.free_rocking_with_rolling_resistance(0.8, mu_r)[0][-1]) < 5e-3  # where it sticks


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_contact_forces_over_random_bang_bang(backend):
    env = EllipticCylinderEnv(task="h2v", backend=backend)
    rng = np.random.default_rng(3)
    actions = rng.integers(0, 3, 100)
    infos = run(env, actions)
    states = ref.solve(0.0, 0.0, (actions - 1) * 1e-3)
    mg = M * ref.G
    for info, state, action in zip(infos, states, actions, strict=True):
        normal, friction = ref.contact_forces(state[0], state[1], (action - 1) * 1e-3)
        assert info["normal_force"] == pytest.approx(normal, abs=1e-2 * mg)
        assert info["friction_force"] == pytest.approx(friction, abs=1e-2 * mg)
        assert info["contact"] == "rolling"
    spread = np.ptp([i["normal_force"] for i in infos]) + np.ptp([i["friction_force"] for i in infos])
    assert spread > 0.2 * mg  # the forces move far more than the error allowed


def hop_start(fraction: float) -> tuple[float, float]:
    """A free-rolling start 0.8 rad before the top whose speed over the top is fraction × √(g a/(a² − b²))."""
    theta0 = math.pi / 2 - 0.8
    cyl = Plant().cylinder
    top = fraction * ref.hop_speed()
    energy = cyl.energy(math.pi / 2, top)
    return theta0, math.sqrt(2 * (energy - cyl.potential_energy(theta0)) / cyl.inertia(theta0))


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_hop_onset_matches_between_backends(fraction):
    theta0, omega0 = hop_start(fraction)
    labels = {}
    for backend in ("analytic", "mujoco"):
        env = EllipticCylinderEnv(task="h2v", backend=backend)
        infos = run(env, [1] * 6, theta0, omega0)  # 60 ms: over the top at about 26 rad/s
        labels[backend] = [i["contact"] for i in infos]
    if fraction < 1:
        assert labels["analytic"] == labels["mujoco"] == ["rolling"] * 6
    else:  # as N falls to 0, friction lets go first: the model ends slipping or airborne
        first = {b: next(k for k, c in enumerate(labels[b]) if c != "rolling") for b in labels}
        assert abs(first["analytic"] - first["mujoco"]) <= 1, labels
        assert all(len(labels[b]) == first[b] + 1 for b in labels)  # each backend's episode ends there


def test_slip_onset_matches_between_backends():
    rng = np.random.default_rng(0)
    actions = np.where(rng.random(100) < 0.5, 0, 2)
    first = {}
    for backend in ("analytic", "mujoco"):
        env = EllipticCylinderEnv(task="h2v", backend=backend, friction=0.2)
        labels = [i["contact"] for i in run(env, actions)]
        first[backend] = next(k for k, c in enumerate(labels) if c == "slipping")
    assert first["analytic"] > 5  # not at once: the test would then show nothing
    assert abs(first["analytic"] - first["mujoco"]) <= 2, first


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"viscous": -1e-5}, "viscous must be a finite number >= 0"),
        ({"rolling_resistance": float("nan")}, "rolling_resistance must be a finite number >= 0"),
        ({"friction": 0.0}, "friction must be a finite number > 0"),
        ({"actuator_lag": -0.01}, "actuator_lag must be a finite number >= 0 s"),
        ({"actuation": "magnet"}, "valid: ['torque', 'field']"),
        ({"tau_rate_max": -1.0}, "tau_rate_max must be a finite number >= 0"),
        ({"tau_rate_max": 0.1, "actuator_lag": 0.005}, "one actuator model at a time"),
        ({"tau_rate_max": 0.1, "actuation": "field"}, "tau_rate_max limits a torque source"),
        ({"magnet_angle": 0.3}, "magnet_angle is for actuation='field'"),
        ({"actuation": "field", "magnet_angle": float("inf")}, "magnet_angle must be a finite number"),
        ({"mass": 0.0}, "mass must be a finite number > 0"),
    ],
)
def test_bad_values_name_the_valid_range(values, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        EllipticCylinderEnv(backend="analytic", **values)


def test_an_unknown_plant_value_is_a_type_error():
    with pytest.raises(TypeError, match="damping"):
        EllipticCylinderEnv(backend="analytic", damping=1e-5)


@pytest.mark.parametrize("term", [*TERMS, "rolling resistance"])
def test_floats_and_arrays_step_alike(term):
    """The plant's step has a float path (the env's) and an array path (the vector env's, the DP's)."""
    plant = Plant(rolling_resistance=3e-4) if term == "rolling resistance" else Plant(**TERMS[term][0])
    rng = np.random.default_rng(5)
    theta, omega = rng.uniform(-1, 2, 16), rng.uniform(-4, 4, 16)
    omega[:4] = 0.0  # some at rest: the stick test
    command = tuple(
        rng.uniform(-1, 1, 16) * (1e-3 if plant.actuation == "torque" else 1) for _ in range(plant.actuator_size)
    )
    state = tuple(
        rng.uniform(-1, 1, 16) * (1e-3 if plant.actuation == "torque" else 1) for _ in range(plant.actuator_size)
    )
    vec = plant.advance(theta, omega, np.zeros(16), command, state)
    for i in range(16):
        one = plant.advance(float(theta[i]), float(omega[i]), 0.0, tuple(float(c[i]) for c in command),
                            tuple(float(q[i]) for q in state))  # fmt: skip
        np.testing.assert_allclose([vec[0][i], vec[1][i], vec[2][i]], one[:3], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose([q[i] for q in vec[3]], one[3], rtol=1e-12, atol=1e-18)


def test_gym_make_takes_the_plant_whole_or_by_its_values():
    import gymnasium as gym

    import mjcyl  # noqa: F401  (registers the env)

    plant = Plant(viscous=3e-5, actuator_lag=5e-3)
    whole = gym.make("mjcyl/EllipticCylinder-v0", backend="analytic", plant=plant)
    named = gym.make("mjcyl/EllipticCylinder-v0", backend="analytic", viscous=3e-5, actuator_lag=5e-3)
    assert whole.unwrapped.plant == named.unwrapped.plant == plant
    changed = gym.make("mjcyl/EllipticCylinder-v0", backend="analytic", plant=plant, mass=0.025)
    assert changed.unwrapped.plant == plant.replace(mass=0.025)
