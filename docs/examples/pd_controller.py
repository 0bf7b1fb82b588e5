"""A controller written outside mjcyl: PD on the angle error with the gravity torque fed forward,
saturated at the torque limit. Play it with `mjcyl evaluate --controller docs/examples/pd_controller.py:make`."""

from mjcyl.control import Controller, Design, Reading


class GravityPD(Controller):
    action_type = "continuous"  # a torque [N m]; "discrete" would return 0, 1 or 2

    def __init__(self, design: Design, kp: float = 0.02, kd: float = 0.004) -> None:
        self.cylinder, self.tau_max = design.plant.cylinder, design.tau_max  # the nominal cylinder's
        self.kp, self.kd = kp, kd  # N m/rad, N m s/rad

    def act(self, r: Reading) -> float:
        omega = 0.0 if r.omega is None else r.omega  # None: the sensor gives the angle alone
        hold = -float(self.cylinder.potential_torque(r.theta))  # what balances gravity here
        tau = hold + self.kp * (r.theta_ref - r.theta) - self.kd * omega
        return max(-self.tau_max, min(self.tau_max, tau))


def make(design: Design) -> GravityPD:
    """The factory: mjcyl calls it with what the designer knows, and plays what it returns."""
    return GravityPD(design)
