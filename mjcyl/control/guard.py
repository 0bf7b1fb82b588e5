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

# s: the longest one step may take: against a controller that hangs, not a real-time bound (the
# control period is 10 ms; the step times are recorded, so whether a controller keeps it is seen).
# The MPC's solves took up to 4.5 s on a loaded machine (scripts/mpc_study.py: its median 0.28 s there).
STEP_BUDGET = 10.0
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
    """A caller `call(f, *args) -> (f(*args), seconds)` of the controller's methods that turns what the call raises into
    ControllerFailure, and a call over `budget` seconds too. In the main thread (Unix) an alarm stops
    a call that runs past it; elsewhere it is judged when it returns."""
    alarm = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()

    def overrun(signum, frame):
        raise _Overrun

    def call(f: Callable, *args: object) -> tuple[object, float]:
        start = time.perf_counter()
        try:
            if alarm:
                signal.setitimer(signal.ITIMER_REAL, budget)
            try:
                action = f(*args)
            finally:
                if alarm:
                    signal.setitimer(signal.ITIMER_REAL, 0.0)
        except _Overrun:
            raise ControllerFailure(f"took over its budget of {budget:g} s for one step") from None
        except Exception as error:  # the controller's own: reported as the case's failure, not raised on
            raise ControllerFailure(f"raised {type(error).__name__}: {error}") from error
        seconds = time.perf_counter() - start
        if seconds > budget:
            raise ControllerFailure(f"took {seconds:.3g} s for one step, over its budget of {budget:g} s")
        return action, seconds

    previous = signal.signal(signal.SIGALRM, overrun) if alarm else None
    try:
        yield call
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)
