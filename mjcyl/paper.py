"""The paper's reported results (Marczewski et al., Tables 2-4), as data, and the test of beating them.

The sweep is over the mass m (a = 34 mm) and the semi-major axis a (m = 20 g), with b = 26 mm
throughout; m 20 g, a 34 mm is the default cylinder. Table 3 gives ISE and ITSE for h2v and h2h
over the sweep; Table 4 the settling time and error band of every task, at the defaults only;
Table 2 the training episode with the best average reward, and that reward, over the sweep.
"""

from __future__ import annotations

from typing import NamedTuple

METHODS = ("RL", "SU")  # the paper's DQN, and its swing-up + LQR
SWEEP_B = 0.026  # m: b in every experiment
DEFAULT = (20, 34)  # (m in g, a in mm)
MASS_SWEEP = ((15, 34), (20, 34), (25, 34))
A_SWEEP = ((20, 28), (20, 30), (20, 32), (20, 34), (20, 36))


class Reported(NamedTuple):
    settling_time: float | None  # s (Table 4; defaults only)
    ise: float | None  # rad² s (Table 3; h2v and h2h only)
    itse: float | None  # rad² s² (Table 3)
    error_band: float | None  # rad (Table 4)


# Table 3: (task, m g, a mm) -> {method: (ISE, ITSE)}.
_TABLE3_ROWS = {  # (m, a): h2v RL, h2v SU, h2h RL, h2h SU ISE; then the same four ITSE
    (15, 34): (0.39, 3.22, 3.05, 12.78, 0.04, 2.42, 0.70, 7.89),
    (20, 34): (1.00, 3.09, 4.54, 12.87, 0.17, 1.86, 1.14, 8.10),
    (25, 34): (1.39, 2.85, 5.49, 12.55, 0.30, 1.54, 1.56, 7.98),
    (20, 28): (0.40, 0.70, 2.16, 22.43, 0.04, 0.15, 0.30, 24.29),
    (20, 30): (0.39, 0.65, 2.42, 16.60, 0.038, 0.14, 0.39, 13.28),
    (20, 32): (0.43, 3.56, 3.08, 14.20, 0.049, 3.09, 0.66, 9.74),
    (20, 36): (1.60, 2.64, 5.94, 11.58, 0.60, 1.30, 2.00, 6.81),
}
TABLE3: dict[tuple[str, int, int], dict[str, tuple[float, float]]] = {}
for (_m, _a), _v in _TABLE3_ROWS.items():
    TABLE3[("h2v", _m, _a)] = {"RL": (_v[0], _v[4]), "SU": (_v[1], _v[5])}
    TABLE3[("h2h", _m, _a)] = {"RL": (_v[2], _v[6]), "SU": (_v[3], _v[7])}

# Table 4, at the defaults: task -> {method: (settling time s, error band rad)}.
TABLE4: dict[str, dict[str, tuple[float, float]]] = {
    "v2v": {"SU": (0.72, 0.063), "RL": (0.81, 0.031)},
    "h2v": {"SU": (1.45, 0.031), "RL": (0.68, 0.024)},
    "h2h": {"SU": (2.43, 0.063), "RL": (1.46, 0.057)},
    "v2h": {"SU": (1.20, 0.031), "RL": (0.83, 0.013)},
}

# Table 2: (task, m g, a mm) -> (episode of the best average training reward, that reward).
TABLE2: dict[tuple[str, int, int], tuple[int, float]] = {
    ("h2v", 15, 34): (267, 1.3359),
    ("h2v", 20, 34): (653, 1.6466),
    ("h2v", 25, 34): (759, 0.8233),
    ("h2v", 20, 28): (123, 1.0423),
    ("h2v", 20, 30): (175, 1.3669),
    ("h2v", 20, 32): (185, 1.0719),
    ("h2v", 20, 36): (989, 0.7283),
    ("h2h", 15, 34): (156, 0.8308),
    ("h2h", 20, 34): (687, 0.6614),
    ("h2h", 25, 34): (723, 0.5390),
    ("h2h", 20, 28): (263, 0.8270),
    ("h2h", 20, 30): (549, 0.8299),
    ("h2h", 20, 32): (484, 0.7561),
    ("h2h", 20, 36): (920, 0.6349),
}


def sweep_key(mass: float, a: float, b: float = SWEEP_B) -> tuple[int, int] | None:
    """(m in g, a in mm) if the cylinder is one of the paper's, else None."""
    m_g, a_mm = round(mass * 1e3, 6), round(a * 1e3, 6)
    if abs(b - SWEEP_B) > 1e-9 or m_g != int(m_g) or a_mm != int(a_mm):
        return None
    key = (int(m_g), int(a_mm))
    return key if key in _TABLE3_ROWS else None


def reported(method: str, task: str, mass: float = 0.020, a: float = 0.034, b: float = SWEEP_B) -> Reported | None:
    """What the paper reports for `method` ("RL" | "SU") on this task and cylinder (None where it
    reports nothing: another cylinder)."""
    if method not in METHODS:
        raise ValueError(f"unknown paper method {method!r}; valid: {list(METHODS)}")
    key = sweep_key(mass, a, b)
    if key is None:
        return None
    ise, itse = TABLE3.get((task, *key), {}).get(method, (None, None))
    settling, band = TABLE4[task][method] if key == DEFAULT else (None, None)
    if ise is None and settling is None:
        return None
    return Reported(settling, ise, itse, band)


def _on_default(method: str, task: str) -> Reported:
    found = reported(method, task)
    assert found is not None  # Table 4 reports every task on the default cylinder
    return found


# The paper's results on the default cylinder, by task.
PAPER_RL: dict[str, Reported] = {task: _on_default("RL", task) for task in TABLE4}
PAPER_SU: dict[str, Reported] = {task: _on_default("SU", task) for task in TABLE4}


def beats_paper_rl(task: str, metrics: dict, mass: float = 0.020, a: float = 0.034, b: float = SWEEP_B) -> bool:
    """Settles, no later than the paper's DQN where it gives a settling time (the defaults), and
    with no larger ISE where it gives one. False where the paper reports nothing for this cylinder."""
    paper = reported("RL", task, mass, a, b)
    if paper is None or metrics["settling_time"] is None:  # it must settle, wherever compared
        return False
    if paper.settling_time is not None and metrics["settling_time"] > paper.settling_time:
        return False
    return paper.ise is None or metrics["ise"] <= paper.ise
