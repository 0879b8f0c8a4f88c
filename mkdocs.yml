site_name: varauto
site_description: Variable autonomy for robots, by reinforcement learning with user commands
docs_dir: docs
site_dir: build/site
nav:
  - Model: model.md
  - Maps: maps.md
  - Control: control.md
  - Learning: learning.md
  - Web app: web.md
  - Experiments: experiments.md
  - Sweeps: sweeps.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: google
