"""Which config meets the goals on which task, as data: `mjcyl train --task T --algo A` trains
`RECIPES[A][T]` unless `--config` names another. A pair with no recipe trains the algorithm's own
config and says that it is experimental there. docs/recipes.md is generated from this table
(`python scripts/recipes_table.py`); each entry says what was measured (docs/training.md has the runs).

The goals: a DQN beats the paper's DQN (mjcyl.paper); a continuous policy also holds within 2 mrad
and still settles with the sensor one step late (docs/training.md, issue 17). The TD3 seeds were
counted before issue 28 made a broken contact end the episode with a charge; TD3's training differs
from that rule on (from its first evaluation with learning), and seed 0 of each was trained again
since (scripts/recipe_check.py, docs/recipe-check.md).
"""

from __future__ import annotations

from typing import NamedTuple

from mjcyl.tasks import TASKS
from mjcyl.training.config import TrainConfig, get_config


class Recipe(NamedTuple):
    config: str  # a name of mjcyl.training.config.CONFIGS
    measured: str  # what meeting the goals rests on


BEFORE_28 = "before issue 28"  # its contact rule changed TD3's training; seed 0 trained again since
ES_29 = "ES's hold weight 30 and 450 generations"  # issue 29: with weight 1, h2v's seed 0 held 4.4 mrad off
FAST = Recipe("fast", "beats the paper's DQN on 5 of 5 seeds (scripts/stopping_rule.py)")
RECIPES: dict[str, dict[str, Recipe]] = {
    "dqn": dict.fromkeys(TASKS, FAST),
    "td3": {
        "v2h": Recipe("td3-es", f"every goal on seed 0, also with {ES_29} (td3: 1.051 x, misses ISE)"),
        "v2v": Recipe("td3-latency", f"every goal on 5 of 5 seeds, 131-415 s, {BEFORE_28}; seed 0 since: every goal"),
        "h2v": Recipe(
            "td3-es", f"every goal on 5 of 5 seeds, 382-473 s, {BEFORE_28}; seed 0 since: every goal, with {ES_29}"
        ),
        "h2h": Recipe(
            "td3-es", f"every goal on 5 of 5 seeds, 435-514 s, {BEFORE_28}; seed 0 since: every goal, with {ES_29}"
        ),
    },
    "sac": {"v2v": Recipe("sac", "every goal on 1 of 5 seeds (seed 0, 105 s): experimental")},
    "ppo": {},  # no task: PPO's own config never met the goals (docs/training.md)
}


def recipe(algo: str, task: str) -> Recipe | None:
    """The recipe that meets the goals for `algo` on `task`, or None where none does."""
    return RECIPES[algo].get(task)


def config_for(task: str, algo: str | None = None, config: str | None = None) -> tuple[TrainConfig, str | None]:
    """What `mjcyl train` trains: the config named (it must be of `algo`, if given), else the recipe for
    `algo` (default dqn) on `task`, else the algorithm's own config with a line saying so."""
    if config is not None:
        chosen = get_config(config)
        if algo and chosen.algo != algo:
            raise ValueError(f"--config {config} trains {chosen.algo.upper()}, not --algo {algo}")
        return chosen, None
    algo = algo or "dqn"
    found = recipe(algo, task)
    if found is not None:
        return get_config(found.config), None
    return get_config(algo), (
        f"no recipe meets the goals for {algo} on {task} (docs/recipes.md): training the experimental "
        f"config {algo!r}; for a policy that does, use --algo {'td3' if algo != 'td3' else 'dqn'}"
    )


def markdown_table() -> str:
    """docs/recipes.md's table: every task and algorithm, the config `mjcyl train` picks, the evidence."""
    lines = ["| task | --algo | config trained | measured |", "|---|---|---|---|"]
    for algo, by_task in RECIPES.items():
        for task in TASKS:
            found = by_task.get(task)
            config, measured = found if found else (f"{algo} (experimental)", "no recipe meets the goals here")
            lines.append(f"| {task} | {algo} | `{config}` | {measured} |")
    return "\n".join(lines)
