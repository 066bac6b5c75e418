# The documentation site: `mkdocs build --strict` (or `mkdocs serve`), with `pip install -e ".[docs]"`.
# The task pages, the human-simulator page and the leaderboard tables are generated at build time
# by docs/hooks.py from the env docstrings, tasks/*.toml and leaderboards/*.md
# (hrc_bench/leaderboard/docs_pages.py); nothing is fetched from the network.
site_name: hrc-bench
site_description: A benchmark suite for learning in human-robot collaboration
docs_dir: docs
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py
watch:                   # for `mkdocs serve`; a changed docstring needs a restart (the hook imports it once)
  - tasks
  - leaderboards

theme:
  name: material
  font: false            # no Google fonts: the build and the site fetch nothing
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

plugins:
  - search

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  omitted_files: warn     # a page missing from the nav fails --strict
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Getting started: index.md
  - Tasks:
      - Overview: tasks/index.md
      - tasks/letter_assembly.md
      - tasks/warehouse_collect.md
      - tasks/cobot_pick_place.md
      - tasks/teleop_assist.md
      - tasks/station_assist.md
  - Human simulators: humans.md
  - Add a method: add-a-method.md
  - Submit: submit.md
  - Leaderboards:
      - Tables: leaderboards.md
      - Scoring: scoring.md
  - Design: DESIGN.md
