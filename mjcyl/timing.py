"""The control timing that every layer shares (env, vector env, rollouts, renders, DP): kept below
them all so that none of them imports another for a constant."""

CONTROL_DT = 0.01  # s: the controller acts at 100 Hz (paper, Section 5)
ANALYTIC_SUBSTEPS = 10  # RK4 steps per control period: 1 kHz physics, as the paper samples
EPISODE_STEPS = 2048  # control steps per episode (20.48 s), as the paper trains
MAX_HISTORY = 32  # control steps of readings a history policy may keep (0.32 s): past any latency it is to meet
