"""A bench as an mjcyl Device: a camera that tracks the cylinder's angle and a coil driver that sets the
field. `mjcyl.realtime.run_loop(BenchDevice(camera, coil), controller, ...)` then runs any controller on it
at 100 Hz, stopping the coil on a missed deadline budget, a bad command or a state out of bounds."""

import time

from mjcyl.realtime import Device, Sample


class BenchDevice(Device):
    action_type = "continuous"  # torques [N m]

    def __init__(self, camera, coil, newton_metres_per_ampere: float, tau_max: float = 1e-3) -> None:
        self.camera = camera  # camera() -> (timestamp [s, time.perf_counter's clock], theta [rad]): the last frame's
        self.coil = coil  # coil(amperes): set the driver's current
        self.gain, self.tau_max = newton_metres_per_ampere, tau_max
        self.last: tuple[float, float] | None = None

    def start(self) -> float:
        self.coil(0.0)
        self.last = self.camera()
        return self.last[0]

    def read(self) -> Sample:
        t, theta = self.camera()
        t0, theta0 = self.last or (t, theta)
        omega = (theta - theta0) / (t - t0) if t > t0 else None  # or None and mjcyl's Kalman estimator
        self.last = (t, theta)
        return Sample(t, theta, omega)

    def command(self, torque: float) -> None:
        self.coil(torque / self.gain)

    def stop(self) -> None:
        self.coil(0.0)
        time.sleep(0.05)  # let the driver settle at zero before letting go
