"""Write docs/recipes.md from mjcyl.training.recipes (the table `mjcyl train` picks its config from).

python scripts/recipes_table.py [--out docs/recipes.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjcyl.files import write_atomic
from mjcyl.training.recipes import markdown_table

HEADER = """# Training recipes

`mjcyl train --task T --algo A` trains the config below for that task, unless `--config` names
another; where no recipe meets the goals it trains the algorithm's own config and says so. Generated
from `mjcyl/training/recipes.py` by `python scripts/recipes_table.py`; the runs behind each line are in
[training.md](training.md). [recipe-check.md](recipe-check.md) trains each recipe once more from
scratch, as `mjcyl train --task T --algo A` does, and checks its goals (`python scripts/recipe_check.py`).
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/recipes.md"))
    args = parser.parse_args()
    write_atomic(args.out, lambda f: f.write(f"{HEADER}\n{markdown_table()}\n".encode()))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
