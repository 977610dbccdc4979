# The documentation site: `mkdocs build --strict` (in the test command: a broken link or reference fails),
# `mkdocs serve` to read it locally. Needs the `docs` extra: pip install -e ".[docs]".
site_name: drcc_torch
site_description: Distributed robust consensus control of nonlinear multi-agent systems by online ADP, in PyTorch
docs_dir: docs
site_dir: site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - User guide:
      - A run: guide/running.md
      - Configuration: guide/configuration.md
      - Learning: learning.md
      - Critics: guide/critics.md
      - A critic of your own: custom_critic.md
      - Your own components: guide/extending.md
      - Sweeps and monitoring: guide/sweeps.md
      - Interruption and resume: guide/runs.md
      - From Python: guide/python_api.md
      - Reproducing the paper: guide/reproduction.md
      - Defaults: defaults.md
      - Measured defaults: defaults_measured.md
      - Speed: guide/speed.md
      - Performance: performance.md
  - Reference:
      - API: reference/api.md
      - Configuration: reference/configuration.md
  - Contributors:
      - Design and internals: design.md
      - Decision records: decisions/README.md
