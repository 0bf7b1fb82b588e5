"""Recipes as data (issue 29): `mjcyl train --task T --algo A` trains the config that meets the goals
on T, the table in docs/recipes.md is the data's, and a pair without a recipe says so."""

from pathlib import Path

import pytest

from mjcyl.tasks import TASKS
from mjcyl.training.config import CONFIGS
from mjcyl.training.recipes import RECIPES, config_for, markdown_table

DOCS = Path(__file__).resolve().parents[1] / "docs" / "recipes.md"


def test_every_recipe_is_a_config_of_its_algorithm_on_a_known_task():
    for algo, by_task in RECIPES.items():
        assert set(by_task) <= set(TASKS), algo
        for task, recipe in by_task.items():
            assert CONFIGS[recipe.config].algo == algo, (algo, task)


@pytest.mark.parametrize(
    "task, algo, config, trained",
    [("h2v", "td3", None, "td3-es"), ("v2v", "td3", None, "td3-latency"), ("v2h", "td3", None, "td3-es"),
     ("h2h", None, None, "fast"), ("h2v", "td3", "td3-swing", "td3-swing")],
)  # fmt: skip
def test_train_picks_the_recipe_that_meets_the_goals(task, algo, config, trained):
    chosen, note = config_for(task, algo, config)
    assert chosen.name == trained and note is None


def test_a_pair_without_a_recipe_trains_the_algorithms_config_and_says_so():
    chosen, note = config_for("h2v", "ppo")
    assert chosen.name == "ppo" and note is not None and "no recipe" in note and "h2v" in note
    with pytest.raises(ValueError, match="trains TD3, not --algo sac"):
        config_for("h2v", "sac", "td3")


def test_the_docs_table_is_generated_from_the_data():
    assert markdown_table() in DOCS.read_text(), "run python scripts/recipes_table.py"
