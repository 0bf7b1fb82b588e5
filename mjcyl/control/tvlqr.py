"""Trajectory optimization, then a time-varying LQR to track it, then the LQR at the target.

When built, the controller solves the MPC's program (mjcyl.control.mpc: the ISE, the torque bound,
the hop and slip limits) once, from the task's start (at rest or moving) over PLAN seconds (or
longer, where IPOPT finds no plan in PLAN; and where it finds none at all from its first two starts,
from SU's swing-up), ending at the target at rest: the nominal swing-up (x*_k, u*_k). Along it the
step map is linearized, δx_{k+1} = A_k δx_k + B_k δu_k, and the Riccati recursion run backwards
from the target's infinite-horizon cost-to-go S_N (the LQR of mjcyl.control.lqr on the same Q and R):

    K_k = (R + B_kᵀ S_{k+1} B_k)⁻¹ B_kᵀ S_{k+1} A_k,   S_k = Q + A_kᵀ S_{k+1} (A_k − B_k K_k).

Each step k of the plan it plays u*_k − K_k (x − x*_k), after the plan's end the target's LQR
u_eq − K (x − x_ref), both saturated at ±τ_max. Q and R are SU's LQR's (Bryson: 0.05 rad and
1 rad/s cost as much as τ_max). One solve when built; each step a matrix-vector product.
"""

from __future__ import annotations

import numpy as np

from mjcyl.control.base import Controller, Design, Reading, full_state
from mjcyl.control.lqr import linearize, lqr
from mjcyl.control.mpc import W_OMEGA, W_THETA, program, solve, step_map
from mjcyl.control.swingup import LQR_Q, LQR_R_TAU_MAX, SwingUpLQR

PLAN = 2.0  # s: the swing-up with room to arrive at rest (h2h's takes 1.2 s)
# where IPOPT finds no plan that ends at rest in PLAN, these multiples of it are tried in turn. Measured
# on the scorecard's 20 random starts of h2h (docs/leaderboard.md): 6 held with PLAN alone, 18 with these
LONGER = (1.5, 2.0)


class TVLQR(Controller):
    """The controller of the module doc for a design (continuous torque; a torque actuator)."""

    action_type = "continuous"

    def __init__(self, design: Design, plan_s: float = PLAN, torque_weight: float = LQR_R_TAU_MAX) -> None:
        """plan_s: the plan's length, or LONGER times it where IPOPT finds no plan in it; torque_weight:
        R in units of τ_max² (SU's by default); more is softer gains, less noise passed on."""
        import casadi as ca

        self.design, ref, tau_max = design, design.task.theta_ref, design.tau_max
        x0 = np.array([design.task.theta0, design.task.omega0])
        steps = [max(1, round(factor * plan_s / design.dt)) for factor in (1.0, *LONGER)]
        # SU's swing-up as IPOPT's start only where the others fail: every plan found without it stays
        plans = (_plan(design, x0, n, from_su) for from_su in (False, True) for n in steps)
        plan = next((plan for plan in plans if plan is not None), None)
        if plan is None:
            raise RuntimeError(
                f"TVLQR found no plan from {x0[0]:g} rad, {x0[1]:g} rad/s to {ref:g} rad at rest in "
                f"{plan_s:g} s or {' or '.join(f'{f * plan_s:g}' for f in LONGER)} s, with IPOPT started "
                "from the straight line, the soft-ended plan and SU's swing-up"
            )
        self.x_plan, self.u_plan = plan
        n = len(self.u_plan)
        advance = step_map(design)
        x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
        jacobians = ca.Function("AB", [x, u], [ca.jacobian(advance(x, u), x), ca.jacobian(advance(x, u), u)])
        self.R = np.array([[torque_weight / tau_max**2]])
        A_ref, B_ref, self.tau_eq = linearize(design.plant.replace(actuator_lag=0.0), ref, design.dt)
        self.K_ref, S = lqr(A_ref, B_ref, LQR_Q, self.R)
        self.gains = np.empty((n, 1, 2))
        for k in reversed(range(n)):
            A, B = (np.asarray(m) for m in jacobians(self.x_plan[:, k], self.u_plan[k]))
            K = np.linalg.solve(self.R + B.T @ S @ B, B.T @ S @ A)
            S = LQR_Q + A.T @ S @ (A - B @ K)
            self.gains[k] = K

    def act(self, reading: Reading) -> float:
        x = np.array(full_state(reading, "TVLQR"))
        k = round(reading.t / self.design.dt)
        if k < len(self.gains):
            tau = float(self.u_plan[k] - (self.gains[k] @ (x - self.x_plan[:, k]))[0])
        else:
            tau = float(self.tau_eq - (self.K_ref @ (x - [self.design.task.theta_ref, 0.0]))[0])
        tau_max = self.design.tau_max
        return min(tau_max, max(-tau_max, tau))


def _plan(design: Design, x0: np.ndarray, n: int, from_su: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
    """The plan of n steps from x0 that ends at the target at rest, of least ISE; None if IPOPT finds
    none. The program is not convex: IPOPT is started twice, from the straight line to the target and
    from the plan of the MPC's soft-ended program (solved from standing still), or with `from_su` once,
    from SU's swing-up on the program's model (which finds plans where those two do not: 3 of the
    scorecard's 80 random starts, docs/leaderboard.md)."""
    import casadi as ca

    ref = design.task.theta_ref
    if from_su:
        guesses = [_su_guess(design, x0, n)]
    else:
        opti, X, U, start, cost = program(design, n)
        opti.minimize(cost + design.dt * (W_THETA * (X[0, n] - ref) ** 2 + W_OMEGA * X[1, n] ** 2))
        soft = solve(opti, X, U, start, x0, np.tile(x0[:, None], (1, n + 1)), np.zeros(n))
        guesses = [(np.linspace(x0, [ref, 0.0], n + 1).T, np.zeros(n)), soft]
    opti, X, U, start, cost = program(design, n)
    opti.subject_to(X[:, n] == ca.vertcat(ref, 0.0))
    opti.minimize(cost)
    plans = []
    for guess in guesses:
        plan = solve(opti, X, U, start, x0, *guess)
        if opti.stats()["success"]:
            plans.append(plan)
    return min(plans, key=lambda p: float(np.sum((p[0][0] - ref) ** 2))) if plans else None


def _su_guess(design: Design, x0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """SU (mjcyl.control.swingup) played for n steps from x0 on the program's own step map: the states
    (2, n + 1) and the torques (n,)."""
    ref = design.task.theta_ref
    su, advance = SwingUpLQR(design.plant, ref, design.dt), step_map(design)
    x, u = np.empty((2, n + 1)), np.empty(n)
    x[:, 0] = x0
    for k in range(n):
        u[k] = su.act(Reading(float(x[0, k]), float(x[1, k]), k * design.dt, ref))
        x[:, k + 1] = np.asarray(advance(x[:, k], u[k])).ravel()
    return x, u
