# The documentation site: `make docs` writes the generated tables (tools/doc_tables.py) and
# builds docs/ into site/ with `mkdocs build --strict` (a broken link, anchor or docstring
# reference fails the build; tests/test_docs.py runs the same build).
site_name: lsrc_env
site_description: >-
  Scout-rover cooperation on regolith fields: a Gymnasium/PettingZoo multi-robot environment
  with footstep sensing, online kriging, traversal risk, planners and a terramechanics truth.
docs_dir: docs
site_dir: site
copyright: Copyright &copy; 2026 The lsrc_env authors (MIT licence)

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    primary: brown
    accent: deep orange

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              ignore_init_summary: true
              # The house style documents related arguments together ("x, y: ...") and
              # types them in the signature, not the docstring.
              warn_unknown_params: false
              warn_missing_types: false
            merge_init_into_class: true
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: env.md
  - Extending: extending.md
  - Pipeline and physics:
      - physics/index.md
      - Terrain: physics/terrain.md
      - Sensing: physics/sensing.md
      - Mapping: physics/mapping.md
      - Local mapper for big fields: local_mapper.md
      - Big fields (100 m, 1 km): big_fields.md
      - Risk: physics/risk.md
      - Terramechanics: physics/terramechanics.md
      - Calibration: physics/calibration.md
      - Science: physics/science.md
      - Planning: physics/planning.md
  - Missions: missions.md
  - Learning: learning.md
  - Benchmarks:
      - Planner benchmark: bench.md
      - Benchmark scripts: benchmarks.md
  - Command line: cli.md
  - Watching: watching.md
  - Performance: performance.md
  - Batched GP: batched_gp.md
  - Batched engine: batched.md
  - Batched team fields: batched_team.md
  - Reliability: reliability.md
  - Development:
      - development.md
      - Design: DESIGN.md
  - API reference:
      - api/index.md
      - scout_rover_v0: api/scout_rover_v0.md
      - Views: api/views.md
      - Environment core: api/env.md
      - Robots: api/robots.md
      - Scenarios: api/scenarios.md
      - Agents: api/agents.md
      - Configs: api/config.md
      - Planning: api/planning.md
      - Missions: api/missions.md
