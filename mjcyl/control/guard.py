"""What the rollout holds every controller to, a user's or ours: an action of the right type, finite and
within range, in time. A controller that breaks it fails the episode at that step, with the reason;
the run that played it (a study, a scorecard) goes on with its other cases.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from numbers import Integral, Real

# s of CPU one step may use: against a controller that runs away, not a real-time bound (the control
# period is 10 ms; the step times are recorded, so whether a controller keeps it is seen). The MPC's
# solves took up to 4.5 s on a loaded machine (scripts/mpc_study.py: its median 0.28 s there). CPU,
# not wall time: a scoring worker starved by other work on a shared machine (its wall clock running
# on while it waits for a core) must not fail a controller that did nothing wrong, and did (2 of 1424
# robust DQN cases, when a worker was paused).
STEP_BUDGET = 10.0
HUNG_FACTOR = 10.0  # a step with no action after this many budgets of wall time hung (asleep, blocked)
TOLERANCE = 1e-9  # relative: a torque this far over τ_max is rounding, not out of range


class ControllerFailure(Exception):
    """The controller broke the protocol: raised, returned a bad action, or overran its budget."""


class _Overrun(BaseException):  # raised inside the controller's code by the alarm: not an Exception it may catch
    pass


def checked_action(action: object, action_type: str, tau_max: float, torque: bool) -> int | float:
    """The action as the env takes it: a discrete one an int of 0, 1, 2; a continuous one a finite
    real number, with a torque actuator within ±τ_max (a field's angle may be any). ControllerFailure
    otherwise."""
    if isinstance(action, bool) or not isinstance(action, Real):
        raise ControllerFailure(f"returned {type(action).__name__} {action!r:.60}, not a number")
    if action_type == "discrete":
        if not isinstance(action, Integral) or int(action) not in (0, 1, 2):
            raise ControllerFailure(f"returned {action!r}: a discrete action is 0, 1 or 2 (−τ_max, 0, +τ_max)")
        return int(action)
    value = float(action)
    if not math.isfinite(value):
        raise ControllerFailure(f"returned {value}")
    if torque and abs(value) > tau_max * (1 + TOLERANCE):
        raise ControllerFailure(f"returned {value:.4g} N m, beyond the torque limit ±{tau_max:g} N m")
    return value


@contextlib.contextmanager
def timed_calls(budget: float = STEP_BUDGET) -> Iterator[Callable[..., tuple[object, float]]]:
    """A caller `call(f, *args) -> (f(*args), seconds)` of the controller's methods that turns what the call
    raises into ControllerFailure, and a call over `budget` seconds of CPU (the process's), or with no
    answer after HUNG_FACTOR x `budget` of wall time, too. In the main thread (Unix) timers stop a
    call that runs past either; elsewhere it is judged when it returns. `seconds` is the wall time."""
    timers = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    hung = HUNG_FACTOR * budget

    def over_cpu(signum, frame):
        raise _Overrun(f"used over its budget of {budget:g} s of CPU for one step")

    def over_wall(signum, frame):
        raise _Overrun(f"gave no action within {hung:g} s: hung")

    def arm(cpu: float, wall: float) -> None:
        signal.setitimer(signal.ITIMER_PROF, cpu)
        signal.setitimer(signal.ITIMER_REAL, wall)

    def call(f: Callable, *args: object) -> tuple[object, float]:
        start, cpu_start = time.perf_counter(), time.process_time()
        try:
            if timers:
                arm(budget, hung)
            try:
                action = f(*args)
            finally:
                if timers:
                    arm(0.0, 0.0)
        except _Overrun as overrun:
            raise ControllerFailure(str(overrun)) from None
        except Exception as error:  # the controller's own: reported as the case's failure, not raised on
            raise ControllerFailure(f"raised {type(error).__name__}: {error}") from error
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        if cpu > budget:
            raise ControllerFailure(f"used {cpu:.3g} s of CPU for one step, over its budget of {budget:g} s")
        if seconds > hung:
            raise ControllerFailure(f"took {seconds:.3g} s for one step: hung (over {hung:g} s)")
        return action, seconds

    previous = (signal.signal(signal.SIGPROF, over_cpu), signal.signal(signal.SIGALRM, over_wall)) if timers else None
    try:
        yield call
    finally:
        if timers and previous is not None:
            arm(0.0, 0.0)
            signal.signal(signal.SIGPROF, previous[0])
            signal.signal(signal.SIGALRM, previous[1])
