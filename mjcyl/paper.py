"""The paper's reported results that our controllers are measured against (m 20 g, a 34 mm, b 26 mm)."""

from __future__ import annotations

from typing import NamedTuple


class Reported(NamedTuple):
    settling_time: float  # s (Table 4)
    ise: float | None  # rad² s (Table 3; the paper gives it for h2v and h2h only)
    itse: float | None  # rad² s² (Table 3)


# The paper's DQN ("reinforcement learning" columns of Tables 3 and 4).
PAPER_RL: dict[str, Reported] = {
    "v2v": Reported(0.81, None, None),
    "h2v": Reported(0.68, 1.00, 0.17),
    "h2h": Reported(1.46, 4.54, 1.14),
    "v2h": Reported(0.83, None, None),
}

# The paper's swing-up + LQR ("swing-up" columns of the same tables).
PAPER_SU: dict[str, Reported] = {
    "v2v": Reported(0.72, None, None),
    "h2v": Reported(1.45, 3.09, 1.86),
    "h2h": Reported(2.43, 12.87, 8.10),
    "v2h": Reported(1.20, None, None),
}


def beats_paper_rl(task: str, metrics: dict) -> bool:
    """Settles no later than the paper's DQN, and with no larger ISE where the paper gives one."""
    paper = PAPER_RL[task]
    settled = metrics["settling_time"] is not None and metrics["settling_time"] <= paper.settling_time
    return settled and (paper.ise is None or metrics["ise"] <= paper.ise)
