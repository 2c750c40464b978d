site_name: demoreel
site_description: >-
  Learn robot trajectories from human demonstrations: Kinect v2 takes in MCAP, cleaning,
  Baxter inverse kinematics, Dynamic Movement Primitives, Rerun replay and HTML reports.
docs_dir: docs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false          # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: indigo

# The hook is Python for the build, not a page.
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/api_sources.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            extensions:
              - docs/hooks/griffe_docstrings.py:DemoreelDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            heading_level: 3
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite
  - pymdownx.superfences

nav:
  - Home: index.md
  - Install: install.md
  - Tutorial: tutorial.md
  - Examples: examples.md
  - Guides:
      - Choosing offsets: offsets.md
      - Archives and Dask: archives.md
  - Commands:
      - commands/index.md
      - demo: commands/demo.md
      - synth: commands/synth.md
      - info: commands/info.md
      - import: commands/import.md
      - record: commands/record.md
      - stream-synth: commands/stream-synth.md
      - recover: commands/recover.md
      - process: commands/process.md
      - plan: commands/plan.md
      - experiments: commands/experiments.md
      - export: commands/export.md
      - reprocess: commands/reprocess.md
      - learn: commands/learn.md
      - view: commands/view.md
      - inspect: commands/inspect.md
      - report: commands/report.md
  - Reference:
      - Configuration: configuration.md
      - File formats:
          - formats/index.md
          - Take: formats/take.md
          - Derived file: formats/derived.md
          - Task file: formats/task.md
          - Kinect CSV: formats/kinect-csv.md
          - NTU .skeleton: formats/ntu.md
          - BVH motion capture: formats/bvh.md
          - UDP wire format: formats/wire.md
          - Baxter CSV: formats/baxter-csv.md
      - Errors and exit codes: errors.md
      - Python API:
          - api/index.md
          - demoreel.schemas: api/schemas.md
          - demoreel.recorder: api/recorder.md
          - demoreel.pipeline: api/pipeline.md
          - demoreel.replay: api/replay.md
  - Background:
      - The method: method.md
      - "Stage: cleaning": stages/clean.md
      - "Stage: inverse kinematics": stages/ik.md
      - "Stage: DMPs and plans": stages/dmp.md
      - "Tasks: one primitive from many takes": stages/task.md
  - Performance: performance.md
  - Development: development.md
