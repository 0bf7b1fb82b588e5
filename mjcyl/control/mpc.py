"""Nonlinear model-predictive control on the nominal analytic model, solved by CasADi with IPOPT.

Each control step, from the measured (θ, θ̇), the controller solves

    min  Σ_{k<N} Δt [(θ_k − θ_ref)² + R (u_k / τ_max)²]  +  Δt [W_θ (θ_N − θ_ref)² + W_ω θ̇_N²]
    s.t. x_{k+1} = RK4(x_k, u_k)  (the Linden equation of the rolling ellipse, with the viscous loss)
         |u_k| ≤ τ_max,  N_k ≥ 0.1 m g  (no hop),  |F_k| ≤ 0.9 μ N_k  (no slip)

over N = HORIZON / Δt steps by direct multiple shooting, and plays u_0 (held over the step, as the
env holds it). The stage cost is the ISE the benchmark scores, so with a horizon as long as a
swing-up the MPC approaches the DP's optimum with continuous torques. The contact limits are those
of the plant's rolling model (analytic.plant: N = m (g + z̈), F = m ẍ) with the margins of its safe
speed. Each solve starts from the last one's plan shifted by a step; the first is solved when the
controller is built, from the task's start (at rest or moving), so no step waits for a cold solve.

What the model leaves out: rolling resistance, actuator lag and slew limits (the plant may have
them; the MPC is designed on the nominal cylinder and plays against the true one). A field actuator
is refused: its torque depends on the angle in a way this model does not carry.
"""

from __future__ import annotations

import numpy as np

from mjcyl.control.base import Controller, Design, Reading, full_state

HORIZON = 1.2  # s: h2h's swing-up takes 1.2 s (the DP's), the longest of the four tasks
SUBSTEPS = 2  # RK4 steps per control step in the prediction (5 ms; the plant integrates at 1 ms)
R = 1e-3  # the torque's weight, in τ_max²: a regularizer (bang-bang is ISE-optimal), not a trade
W_THETA, W_OMEGA = 10.0, 1.0  # terminal weights (s): the plan must end near the target and slow
NORMAL_MARGIN, FRICTION_MARGIN = 0.1, 0.9  # N ≥ 0.1 m g, |F| ≤ 0.9 μ N: the safe speed's margins
IPOPT: dict = {"print_level": 0, "max_iter": 200, "tol": 1e-8, "sb": "yes"}  # quiet; warm starts converge in a few


def model(design: Design):
    """CasADi functions of the nominal plant: f(x, τ) = (θ̇, θ̈) and the contact forces (N, F)(x, τ)."""
    import casadi as ca

    plant = design.plant
    c = plant.cylinder
    m, a, b, g = c.mass, c.a, c.b, c.g
    theta, omega, tau = ca.SX.sym("theta"), ca.SX.sym("omega"), ca.SX.sym("tau")
    s, co = ca.sin(theta), ca.cos(theta)
    d = a * a * s * s + b * b * co * co
    h = ca.sqrt(d)  # the centre's height over the plane
    h1 = ca.jacobian(h, theta)
    h2 = ca.jacobian(h1, theta)
    inertia = m * (a * a + b * b) / 4 + m * (a**4 * s * s + b**4 * co * co) / d  # about the contact line
    # J θ̈ = τ − m g h' − ½ J' θ̇² − c θ̇ (Lagrange; ½ J' θ̇² = m a² b² (a² − b²) s c θ̇² / d²)
    fictitious = m * a * a * b * b * (a * a - b * b) * s * co * omega * omega / (d * d)
    accel = (tau - m * g * h1 - fictitious - plant.viscous * omega) / inertia
    x = ca.vertcat(theta, omega)
    rates = ca.Function("rates", [x, tau], [ca.vertcat(omega, accel)])
    forces = ca.Function("forces", [x, tau], [m * (g + h2 * omega**2 + h1 * accel), m * (h1 * omega**2 + h * accel)])
    return rates, forces


def step_map(design: Design):
    """x_{k+1} = F(x_k, u) over one control step, as a CasADi function (RK4, SUBSTEPS steps)."""
    import casadi as ca

    rates, _ = model(design)
    h = design.dt / SUBSTEPS
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    step = x
    for _ in range(SUBSTEPS):
        k1 = rates(step, u)
        k2 = rates(step + h / 2 * k1, u)
        k3 = rates(step + h / 2 * k2, u)
        k4 = rates(step + h * k3, u)
        step = step + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("advance", [x, u], [step])


def program(design: Design, steps: int):
    """The module doc's program over `steps` control steps without its terminal cost: (opti, X, U,
    start, cost), X (2, steps + 1) the states, U (1, steps) the torques, start the parameter x_0."""
    import casadi as ca

    if design.plant.actuation != "torque":
        raise ValueError("the model takes a torque actuator; with a field, play SU or the DP")
    if design.action_type != "continuous":
        raise ValueError("the model's controllers play torques: use action_type 'continuous'")
    advance, (_, forces) = step_map(design), model(design)
    p, dt, tau_max, ref = design.plant, design.dt, design.tau_max, design.task.theta_ref
    opti = ca.Opti()
    X, U, start = opti.variable(2, steps + 1), opti.variable(1, steps), opti.parameter(2)
    opti.subject_to(X[:, 0] == start)
    cost = ca.MX(0)
    for k in range(steps):
        opti.subject_to(X[:, k + 1] == advance(X[:, k], U[k]))
        normal, friction = forces(X[:, k], U[k])
        opti.subject_to(normal >= NORMAL_MARGIN * p.mass * p.g)
        grip = FRICTION_MARGIN * p.friction * normal
        opti.subject_to(opti.bounded(-grip, friction, grip))
        cost += dt * ((X[0, k] - ref) ** 2 + R * (U[k] / tau_max) ** 2)
    opti.subject_to(opti.bounded(-tau_max, U, tau_max))
    opti.solver("ipopt", {"print_time": False, "expand": True}, IPOPT)  # expand: SX, faster to evaluate
    return opti, X, U, start, cost


def solve(opti, X, U, start, x: np.ndarray, guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The plan (states, torques) from x, IPOPT started at the guess."""
    opti.set_value(start, x)
    opti.set_initial(X, guess_x)
    opti.set_initial(U, guess_u)
    try:
        solution = opti.solve()
        return np.asarray(solution.value(X)), np.atleast_1d(solution.value(U))
    except RuntimeError:  # IPOPT stopped short (iterations, infeasible start): its last iterate is still a plan
        return np.asarray(opti.debug.value(X)), np.atleast_1d(opti.debug.value(U))


class MPC(Controller):
    """The MPC of the module doc for a design (continuous torque; a torque actuator)."""

    action_type = "continuous"

    def __init__(self, design: Design, horizon: float = HORIZON) -> None:
        self.design, self.steps = design, max(1, round(horizon / design.dt))
        n, ref = self.steps, design.task.theta_ref
        opti, X, U, start, cost = program(design, n)
        opti.minimize(cost + design.dt * (W_THETA * (X[0, n] - ref) ** 2 + W_OMEGA * X[1, n] ** 2))
        self._program = (opti, X, U, start)
        start_state = np.array([design.task.theta0, design.task.omega0])
        self._first = self._solve(start_state, np.tile(start_state[:, None], (1, n + 1)), np.zeros(n))
        self.reset()

    def reset(self) -> None:
        self._plan = self._first  # the solve from the task's start, made when built

    def _solve(self, x: np.ndarray, guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return solve(*self._program, x, guess_x, guess_u)

    def act(self, reading: Reading) -> float:
        x = np.array(full_state(reading, "the MPC"))
        planned_x, planned_u = self._plan
        shifted_x = np.hstack([x[:, None], planned_x[:, 2:], planned_x[:, -1:]])  # the plan a step on, from here
        self._plan = self._solve(x, shifted_x, np.hstack([planned_u[1:], planned_u[-1:]]))
        tau_max = self.design.tau_max
        return float(min(tau_max, max(-tau_max, self._plan[1][0])))
