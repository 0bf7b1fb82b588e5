# The documentation site: `mkdocs build --strict` (CI runs it; a broken link or reference fails it),
# `mkdocs serve` to read it locally. Pages are docs/*.md; the API reference is drawn from the docstrings.
site_name: mjcyl
site_description: An elliptical cylinder rolling under a ±1e-3 N m torque, as a Gymnasium testbed with two backends
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
            heading_level: 2
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.snippets:  # a page includes a file of the repository (--8<-- "path"), so it is the file tested
      base_path: [.]
      check_paths: true
  - pymdownx.highlight
  - pymdownx.superfences
  - md_in_html  # the leaderboard's tables sit in <div class="sortable" markdown>
extra_javascript:
  - javascripts/sortable.js
not_in_nav: |
  reproduce-quick/report.md
  reproduce-tables/report.md
  leaderboard/scorecards/
exclude_docs: |
  recipe-check/
  mpc/
  export/
  realtime/
  mujoco-vec/
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: environment.md
  - Controllers and evaluation: evaluation.md
  - Your controller: your-controller.md
  - Controllers' study: controllers.md
  - Baselines table: baselines.md
  - Realism table: realism-table.md
  - Training: training-guide.md
  - Training recipes: recipes.md
  - Recipes, trained again: recipe-check.md
  - Training studies: training.md
  - Robustness: robustness.md
  - One controller for the bench: bench-controller.md
  - Leaderboard: leaderboard.md
  - Export to a board: export.md
  - On the bench: bench.md
  - Reproducing the paper: reproduce.md
  - Validation: validation.md
  - Files from others: safety.md
  - Architecture: architecture.md
  - Developing: developing.md
  - API reference: api.md
