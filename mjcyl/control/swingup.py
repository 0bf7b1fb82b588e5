"""SU: energy-shaping swing-up blended into an LQR at the target (the paper's baseline, Section 5.3).

    τ_su  = sat(k_E (E*(θ, ω) − E(θ, ω)) s(ω))           energy pumping / braking
    τ_lqr = sat(τ_eq − K x),  x = (θ − θ_ref, ω)           discrete LQR on the 10 ms map
    τ     = α τ_lqr + (1 − α) τ_su,  α = smoothstep on the LQR cost-to-go xᵀ S x

Where the paper is vague we decide (each choice is a named constant below):
- E* is not V(θ_ref) alone: for h2h that injects nothing, for v2v it is the start energy. The law
  steers to the next waypoint between θ and θ_ref — the first upright barrier strictly ahead (its
  energy V_up), else θ_ref itself — along a glide path E* = E_goal + GLIDE · τ_max · |θ − θ_goal|
  while moving towards it: far away that asks for more energy (push), near it for less (brake),
  so the cylinder arrives slowly enough for the LQR to catch. Moving away from the target,
  E* = min(E_goal, V_up − UNDER · barrier): pump a backswing, but never topple over the wrong upright.
- s(ω) is the sign of ω, softened for |ω| < OMEGA_SOFT to a linear ramp that at rest points towards
  the target, so a start at rest (even on an unstable equilibrium) gets going.
- The LQR takes over on a sublevel set of its cost-to-go inside its region of attraction under
  saturation, found by simulation (roa_level), so the hand-over needs no tuned thresholds.
- The error is the unwrapped θ − θ_ref, as the env reports it and the metrics score it: θ_ref + 2π
  is another target, not the same one.

On a plant with losses the pumping law feeds them back: it adds the torque the losses take while
moving, c ω + μ_r m g sgn ω, so the energy follows the same law as without them. With actuator lag
the LQR is designed on the lagged map with the actuator's torque as a third state, which the
controller follows from its own commands. With field actuation the torque it wants is mapped to
the field angle ψ = θ + φ_m + arcsin(τ/τ_max) (continuous actions), or quantized to the field's
three discrete actions like a torque.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from analytic import Plant
from mjcyl.control.base import Controller, Reading, full_state
from mjcyl.control.lqr import linearize, lqr

K_E = 0.8  # N m / J: swing-up gain, the paper's, the same for every task and cylinder
OMEGA_SOFT = 0.05  # rad/s: below this |ω| the sign in the pumping law is a linear ramp
GLIDE_UP = 0.2  # slope of the energy glide path into an upright waypoint, in τ_max (J per rad) ...
GLIDE_REST = 1.3  # ... and into a rest angle (the well below is the LQR's: it catches any arrival)
UNDER = 0.2  # margin under the barrier energy while moving away from the target, in barrier heights
LQR_Q = np.diag([1.0 / 0.05**2, 1.0 / 1.0**2])  # Bryson: 0.05 rad and 1 rad/s cost as much as ...
LQR_R_TAU_MAX = 1.0  # ... τ_max of torque (R = LQR_R_TAU_MAX / τ_max²)
LQR_Q_ACT = 1e-3  # with lag: the actuator's torque off its hold costs little (in τ_max², per step)
BLEND_IN = 0.5  # α = 1 where xᵀSx ≤ BLEND_IN · c_roa, ramping to 0 at c_roa (see roa_level)
ROA_HORIZON = 3.0  # s: a state counts as caught if the saturated LQR brings it to the target in this time


class SwingUpLQR(Controller):
    """The SU controller for one plant and target; returns a torque [N m], or with a field the
    field's angle ψ [rad] that gives it (the env's continuous action), unless `field_angle` is False
    (to be quantized into the three discrete field actions).

    The LQR takes over on the largest sublevel set xᵀ S x ≤ c_roa of its cost-to-go from which the
    saturated LQR alone reaches the target (found by simulation on the analytic model, roa_level).
    """

    action_type = "continuous"

    def __init__(self, plant: Plant, theta_ref: float, dt: float = 0.01, field_angle: bool = True) -> None:
        self.plant, self.theta_ref = plant, float(theta_ref)
        self.cylinder, self.tau_max = plant.cylinder, plant.tau_max
        self.field_angle = field_angle and plant.actuation == "field"
        self.decay = math.exp(-dt / plant.actuator_lag) if plant.actuator_lag else 0.0
        A, B, self.tau_eq = linearize(plant, self.theta_ref, dt)
        if abs(self.tau_eq) >= self.tau_max:
            raise ValueError(
                f"theta_ref {theta_ref:.4f} rad needs a holding torque of {abs(self.tau_eq):.3g} N m, "
                f"more than self.tau_max {self.tau_max:g} N m"
            )
        q = LQR_Q if A.shape[0] == 2 else scipy.linalg.block_diag(LQR_Q, LQR_Q_ACT / self.tau_max**2)
        self.K, self.S = lqr(A, B, q, np.array([[LQR_R_TAU_MAX / self.tau_max**2]]))
        self.c_roa = roa_level(self, dt)
        self.v_up = float(self.cylinder.potential_energy(math.pi / 2))  # energy at every upright, at rest
        self.barrier = self.v_up - float(self.cylinder.potential_energy(0.0))  # m g (a − b)
        self.reset()

    def reset(self) -> None:
        self.applied = 0.0  # the actuator's torque, followed from the commands (lag only): off at the start

    def act(self, reading: Reading) -> float:
        theta, omega = full_state(reading, "SU")
        alpha = self.blend(theta, omega)
        tau_lqr = self.lqr_torque(theta, omega) if alpha > 0 else 0.0
        tau_su = self.swing_up_torque(theta, omega) if alpha < 1 else 0.0
        tau = alpha * tau_lqr + (1.0 - alpha) * tau_su
        if self.decay:
            self.applied = tau + (self.applied - tau) * self.decay
        if self.field_angle:  # the full field at the angle that gives τ now
            psi = theta + self.plant.magnet_angle + math.asin(max(-1.0, min(1.0, tau / self.tau_max)))
            return math.remainder(psi, 2 * math.pi)
        return tau

    # -- the three parts ---------------------------------------------------------------------
    def swing_up_torque(self, theta: float, omega: float) -> float:
        direction = 1.0 if self.theta_ref >= theta else -1.0
        ramp = omega / OMEGA_SOFT  # |ω| < OMEGA_SOFT: linear from the target's direction to sgn ω
        sign = ramp + direction * (1.0 - abs(ramp)) if abs(ramp) < 1.0 else math.copysign(1.0, ramp)
        energy = float(self.cylinder.energy(theta, omega))
        p = self.plant
        losses = p.viscous * omega + p.rolling_resistance * p.mass * p.g * (math.copysign(1.0, omega) if omega else 0.0)
        return self._sat(K_E * (self.target_energy(theta, omega) - energy) * sign + losses)

    def target_energy(self, theta: float, omega: float) -> float:
        """E*(θ, ω): the energy to steer to from here (see the module docstring)."""
        goal = _next_upright(theta, self.theta_ref)
        glide = GLIDE_UP if goal is not None else GLIDE_REST
        if goal is None:
            goal = self.theta_ref
        goal_energy = float(self.cylinder.potential_energy(goal))
        if omega * (self.theta_ref - theta) >= 0.0:  # moving towards the target, or at rest
            return goal_energy + glide * self.tau_max * abs(theta - goal)
        return min(goal_energy, self.v_up - UNDER * self.barrier)

    def lqr_torque(self, theta: float, omega: float) -> float:
        return self._sat(self.tau_eq - (self.K @ self._x(theta, omega)).item())

    def cost_to_go(self, theta: float, omega: float) -> float:
        x = self._x(theta, omega)
        return float(x @ self.S @ x)

    def _x(self, theta: float, omega: float) -> np.ndarray:
        if self.S.shape[0] == 2:
            return np.array([theta - self.theta_ref, omega])
        return np.array([theta - self.theta_ref, omega, self.applied - self.tau_eq])

    def blend(self, theta: float, omega: float) -> float:
        """α: 1 well inside the LQR's region of attraction, 0 outside it, a smoothstep between."""
        u = (1.0 - self.cost_to_go(theta, omega) / self.c_roa) / (1.0 - BLEND_IN)
        u = max(0.0, min(1.0, u))
        return u * u * (3.0 - 2.0 * u)

    def _sat(self, tau: float) -> float:
        return max(-self.tau_max, min(self.tau_max, tau))


def roa_level(su: SwingUpLQR, dt: float, directions: int = 32, levels: int = 40) -> float:
    """The largest c such that the saturated LQR alone brings every state on xᵀ S x = c' ≤ c
    (sampled in `directions` directions and `levels` log-spaced levels) to xᵀ S x < 1e-3 c' within
    ROA_HORIZON, simulated on the analytic model. All samples run in one vectorized rollout. With lag
    the states sampled are those with the actuator at its hold (the slice q = τ_eq)."""
    phi = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
    s2 = su.S[:2, :2]
    root = np.linalg.cholesky(np.linalg.inv(s2))  # x = √c · root · u lies on xᵀ S x = c for |u| = 1
    unit = root @ np.stack([np.cos(phi), np.sin(phi)])
    c = float(np.trace(s2)) * np.logspace(-6, 3, levels)
    x = np.sqrt(c)[:, None, None] * unit[None]  # (levels, 2, directions)
    e, omega = x[:, 0], x[:, 1]
    lagged = su.S.shape[0] == 3
    act = np.full_like(e, su.tau_eq)
    # On the lossless plant (lag kept): with losses, states that pass the target too fast for the
    # saturated LQR no longer swing back into it within the horizon, which shrank c_roa 8-fold at
    # c = 3e-5 and made SU overshoot v2v's target; its arrivals on the glide path are slow anyway.
    plant = su.plant.replace(actuation="torque", magnet_angle=0.0, rolling_resistance=0.0, viscous=0.0)
    for _ in range(round(ROA_HORIZON / dt)):
        tau = su.tau_eq - su.K[0, 0] * e - su.K[0, 1] * omega
        if lagged:
            tau = tau - su.K[0, 2] * (act - su.tau_eq)
        tau = np.clip(tau, -su.tau_max, su.tau_max)
        theta, omega, _, state = plant.advance(su.theta_ref + e, omega, 0.0, (tau,), (act,), dt)
        act = state[0]
        e = theta - su.theta_ref
    d = act - su.tau_eq
    cost = su.S[0, 0] * e * e + 2 * su.S[0, 1] * e * omega + su.S[1, 1] * omega * omega
    if lagged:
        cost = cost + 2 * su.S[0, 2] * e * d + 2 * su.S[1, 2] * omega * d + su.S[2, 2] * d * d
    caught = np.all(cost < 1e-3 * c[:, None], axis=1)
    if not caught[0]:
        raise RuntimeError("the LQR does not stabilize the target even close to it")
    first_miss = np.argmin(caught) if not caught.all() else levels
    return float(c[first_miss - 1])


def _next_upright(theta: float, theta_ref: float) -> float | None:
    """The first upright angle π/2 + kπ after θ on the way to θ_ref (θ excluded, θ_ref included)."""
    tol = 1e-9
    if theta_ref >= theta:
        k = math.floor((theta - math.pi / 2) / math.pi + tol) + 1
        up = math.pi / 2 + k * math.pi
        return up if up <= theta_ref + tol else None
    k = math.ceil((theta - math.pi / 2) / math.pi - tol) - 1
    up = math.pi / 2 + k * math.pi
    return up if up >= theta_ref - tol else None
