"""`mjcyl leaderboard`: the stored scorecards (`mjcyl score`) as one page, a row per controller and
backend, with a bar chart per part and axis and a radar of the five parts.

It reads FROM/scorecards/*/scorecard.json, which it checks as data from anyone (JSON only, the fields
it uses of the types it uses), and writes OUT/leaderboard.md with its figures and a copy of each
scorecard under OUT/leaderboard/, so that the page regenerates from what it shows:
`mjcyl leaderboard --from docs/leaderboard` reads those copies back.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np

from mjcyl.study.robustness import UNITS
from mjcyl.study.scorecard import (
    PARTS,
    PROFILES,
    PULSES,
    RANGES,
    RESET_SPREAD,
    RESETS,
    SCORE_STEPS,
    WEIGHTS,
    axis_values,
)

BACKENDS = ("analytic", "mujoco")
MAX_BYTES = 5_000_000  # a scorecard is ~100 kB: beyond this it is no scorecard
NUMBER = (int, float)


def read_scorecards(folder: Path) -> list[tuple[Path, dict]]:
    """Every scorecard in folder/scorecards/*/scorecard.json, checked, with the folder it is in; best
    score first."""
    paths = sorted((Path(folder) / "scorecards").glob("*/scorecard.json"))
    if not paths:
        raise FileNotFoundError(
            f"no scorecards in {str(Path(folder) / 'scorecards')!r}: run mjcyl score --out {folder}"
        )
    return sorted(((path.parent, read_scorecard(path)) for path in paths), key=lambda found: -found[1]["score"])


def read_scorecard(path: Path) -> dict:
    """One scorecard, or a ValueError that names the file and what is wrong with it."""
    try:
        if path.stat().st_size > MAX_BYTES:
            raise ValueError(f"it is over {MAX_BYTES} bytes")
        card = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
        _check(card)
    except (ValueError, UnicodeDecodeError) as error:
        raise ValueError(f"{str(path)!r} is no scorecard: {error}") from None
    return card


def _no_constant(name: str):
    raise ValueError(f"it holds {name}")


def _check(card: object) -> None:
    if not isinstance(card, dict):
        raise ValueError("not a JSON object")
    for name in ("controller", "label", "backend"):
        if not isinstance(card.get(name), str):
            raise ValueError(f"its {name!r} is no string")
    if card["backend"] not in BACKENDS:
        raise ValueError(f"its backend {card['backend']!r} is none of {list(BACKENDS)}")
    _unit_numbers(card.get("parts"), PARTS, "parts")
    if not isinstance(card.get("score"), NUMBER) or not 0.0 <= card["score"] <= 1.0:
        raise ValueError("its score is no number in [0, 1]")
    tasks, protocol = card.get("tasks"), card.get("protocol")
    if not isinstance(tasks, dict) or not tasks:
        raise ValueError("its tasks are no JSON object of tasks")
    if not isinstance(protocol, dict) or not isinstance(protocol.get("standard"), bool):
        raise ValueError("its protocol does not say whether it is the standard one")
    for task, entry in tasks.items():
        if not isinstance(entry, dict):
            raise ValueError(f"its task {task!r} is no JSON object")
        _unit_numbers(entry.get("parts"), PARTS, f"{task} parts")
        nominal, axes = entry.get("nominal"), entry.get("axes")
        if not isinstance(nominal, dict) or not isinstance(nominal.get("ise_ratio"), NUMBER):
            raise ValueError(f"its {task} nominal episode has no ISE ratio")
        if not isinstance(axes, dict):
            raise ValueError(f"its {task} axes are no JSON object")
        _unit_numbers(
            {axis: value.get("share") if isinstance(value, dict) else None for axis, value in axes.items()},
            tuple(axes),
            f"{task} axes' shares",
        )


def _unit_numbers(values: object, names: tuple[str, ...], what: str) -> None:
    if not isinstance(values, dict) or sorted(values) != sorted(names):
        raise ValueError(f"its {what} are not {list(names)}")
    for name in names:
        value = values[name]
        if isinstance(value, bool) or not isinstance(value, NUMBER) or not 0.0 <= value <= 1.0:
            raise ValueError(f"its {what}' {name!r} is {value!r}, not a number in [0, 1]")


def name_of(card: dict) -> str:
    """The folder name a scorecard is stored under: its label's file stem and its backend."""
    stem = "".join(
        c if c.isalnum() or c in "-_." else "-" for c in card["label"].lower().replace(" (robust)", "-robust")
    )
    return f"{stem}-{card['backend']}"


def build(source: Path, out: Path, command: str) -> Path:
    """Write out/leaderboard.md, its figures and copies of the scorecards from source's scorecards."""
    found = read_scorecards(source)
    cards = [card for _, card in found]
    here = Path(out) / "leaderboard"
    for original, card in found:
        folder = here / "scorecards" / name_of(card)
        if folder.resolve() != original.resolve():
            folder.mkdir(parents=True, exist_ok=True)
            for name in ("scorecard.json", "scorecard.md", "scorecard.png"):
                if (original / name).is_file():
                    shutil.copyfile(original / name, folder / name)
    bars(cards, here / "bars.png")
    radar(cards, here / "radar.png")
    page = markdown(cards, command)
    path = Path(out) / "leaderboard.md"
    from mjcyl.files import write_atomic

    return write_atomic(path, lambda f: f.write(page.encode()))


def markdown(cards: list[dict], command: str) -> str:
    weights = " + ".join(f"{WEIGHTS[p]:g} × {p}" for p in PARTS)
    lines = [
        "# Leaderboard",
        "",
        "<!-- generated: do not edit by hand -->",
        f"Every controller designed for the nominal cylinder and scored by the same runs (`mjcyl score`): a "
        f"nominal episode per task, 21-point sweeps of the plant, sensor and actuator, 50 torque-pulse profiles, "
        f"the lab set's 100 cylinders and 20 random starts, each case against the DP oracle solved for it. "
        f"Score = {weights}, each part in [0, 1] and averaged over the four tasks "
        "([the protocol](#the-protocol)). Click a column's head to sort by it.",
        "",
        f"Regenerate: `{command}`. Score your own controller: "
        "`mjcyl score --controller mine.py:make --out runs/score`, then this command.",
    ]
    for backend in BACKENDS:
        rows = [card for card in cards if card["backend"] == backend]
        if not rows:
            continue
        lines += [
            "",
            f"## {backend}",
            "",
            '<div class="sortable" markdown>',
            "",
            "| controller | score | " + " | ".join(PARTS) + " | ISE / oracle | std(Δτ) / τ_max | ms / step |",
            "|---|" + "---:|" * (len(PARTS) + 4),
        ]
        for card in rows:
            nominal = [entry["nominal"] for entry in card["tasks"].values()]
            marker = "" if card["protocol"]["standard"] else " ‡"
            link = f"[{card['label']}](leaderboard/scorecards/{name_of(card)}/scorecard.md){marker}"
            lines.append(
                f"| {link} | {card['score']:.3f} | "
                + " | ".join(f"{card['parts'][p]:.3f}" for p in PARTS)
                + f" | {_mean(n.get('ise_ratio') for n in nominal):.3f}"
                + f" | {_mean(n.get('torque_step_std') for n in nominal):.3f}"
                + f" | {_mean(n.get('act_ms') for n in nominal):.3g} |"
            )
        lines += ["", "</div>"]
    if any(not card["protocol"]["standard"] for card in cards):
        lines += ["", "‡ a smaller protocol, too slow a controller for the whole one: its scorecard says which."]
    lines += [
        "",
        "ISE / oracle, std(Δτ) / τ_max and ms / step: the nominal episodes' means over the tasks.",
        "",
        "![Each part and axis, a bar per controller](leaderboard/bars.png)",
        "",
        "![The five parts of each controller's score](leaderboard/radar.png)",
        *PROTOCOL,
    ]
    return "\n".join(lines) + "\n"


PROTOCOL = [
    "",
    "## The protocol",
    "",
    f"Every episode is {SCORE_STEPS} steps ({SCORE_STEPS / 100:g} s); a success settles within 0.02 rad of the "
    "target by 3 s and stays there to the end. The controller is built once per task by its factory from the "
    "nominal cylinder and the task's start and target, and told nothing of the case. Per task:",
    "",
    "- **nominal**: one episode, the nominal cylinder with a perfect sensor and actuator;",
    "- **robustness**: one axis at a time, the others nominal (the table below), and "
    f"{PROFILES} episodes with {PULSES} random torque pulses each (σ 10–50 ms, up to 0.5 τ_max, 1 s apart);",
    "- **lab**: the lab set's 100 cylinders (mass, a, τ_max, losses), each with 2 mrad of sensor noise, a step of "
    "latency and 5 ms of actuator lag;",
    f"- **resets**: {RESETS} starts at rest within ±{math.degrees(RESET_SPREAD):g}° of the task's, the "
    "controller built for each start.",
    "",
    "| axis | values |",
    "|---|---|",
    *(
        f"| {axis} | {len(axis_values(axis))} from {RANGES[axis][0]:g} to {RANGES[axis][1]:g} {UNITS[axis]} |"
        for axis in RANGES
    ),
    "",
    "sigma_theta is the sensor's σθ, with σω = 25 σθ rad/s; torque_noise the σ of a Gaussian on the applied "
    "torque; torque_response the applied torque per torque asked, clipped at τ_max.",
    "",
    "Each case has its oracle, the DP solved for that case's cylinder and start with a perfect sensor and "
    "actuator. The parts, each the mean over the tasks: optimality = min(1, oracle ISE / ISE) of the nominal "
    "episode; smoothness = max(0, 1 − std(Δτ)/τ_max) of the nominal episode (RealAIGym's; 0 if it fails); "
    "robustness = the "
    "success share averaged over the axes and the pulses; lab and resets = their success shares. The weights "
    "are chosen: how close to the optimum and how robust weigh most, the lab set next. Each scorecard (a "
    "controller's name above) has every figure behind its row, the CAPS smoothness and the peak torque too.",
]


def _mean(values) -> float:
    numbers = [v for v in values if isinstance(v, NUMBER)]
    return float(np.mean(numbers)) if numbers else math.nan


def _panels(cards: list[dict]) -> list[tuple[str, list[float]]]:
    """(title, one value per card): the score, its parts, then each axis's success share over the tasks."""
    axes: list[str] = []
    for card in cards:
        for entry in card["tasks"].values():
            axes += [axis for axis in entry["axes"] if axis not in axes]
    panels = [("score", [card["score"] for card in cards])]
    panels += [(part, [card["parts"][part] for card in cards]) for part in PARTS]
    panels += [
        (
            f"{axis} (success)",
            [_mean(e["axes"][axis]["share"] for e in c["tasks"].values() if axis in e["axes"]) for c in cards],
        )
        for axis in axes
    ]
    return panels


def bars(cards: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjcyl.files import replacing

    panels = _panels(cards)
    columns = 4
    rows = math.ceil(len(panels) / columns)
    names = [f"{c['label']} ({c['backend'][0]})" for c in cards]
    colours = ["tab:blue" if c["backend"] == "analytic" else "tab:orange" for c in cards]
    fig, grid = plt.subplots(
        rows,
        columns,
        figsize=(3.4 * columns, 0.25 * len(cards) * rows + 1.2 * rows),
        constrained_layout=True,
        squeeze=False,
    )
    for panel, (title, values) in zip(grid.flat, panels, strict=False):
        panel.barh(range(len(cards)), values, color=colours)
        panel.set_yticks(range(len(cards)), names, fontsize=6)
        panel.invert_yaxis()
        panel.set_xlim(0, 1)
        panel.set_title(title, fontsize=9)
        panel.tick_params(axis="x", labelsize=7)
    for panel in list(grid.flat)[len(panels) :]:
        panel.axis("off")
    fig.suptitle("Score, parts and success share per axis (a: analytic, m: mujoco; 1 is the best)", fontsize=10)
    with replacing(Path(path)) as temp:
        fig.savefig(temp, dpi=100)
    plt.close(fig)
    return Path(path)


def radar(cards: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjcyl.files import replacing

    angles = np.linspace(0, 2 * np.pi, len(PARTS), endpoint=False)
    backends = [b for b in BACKENDS if any(c["backend"] == b for c in cards)]
    fig, axes = plt.subplots(
        1,
        len(backends),
        figsize=(5 * len(backends), 5),
        subplot_kw={"polar": True},
        constrained_layout=True,
        squeeze=False,
    )
    for ax, backend in zip(axes.flat, backends, strict=True):
        for card in (c for c in cards if c["backend"] == backend):
            values = [card["parts"][p] for p in PARTS]
            ax.plot([*angles, angles[0]], [*values, values[0]], lw=1.2, label=f"{card['label']} {card['score']:.2f}")
        ax.set_xticks(angles, PARTS, fontsize=8)
        ax.set_ylim(0, 1)
        ax.set_rlabel_position(36)  # between the first two parts, off their labels
        ax.tick_params(axis="y", labelsize=7)
        ax.set_title(backend, fontsize=10)
        ax.legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.35, 1.1))
    with replacing(Path(path)) as temp:
        fig.savefig(temp, dpi=100)
    plt.close(fig)
    return Path(path)
