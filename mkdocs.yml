site_name: kinodyn
site_description: Kinematics, dynamics and control of the Franka Panda (Pinocchio + PyBullet)
docs_dir: docs
strict: true
theme:
  name: readthedocs
  highlightjs: false  # no CDN script: the pages work offline
nav:
  - Getting started: index.md
  - The reference study: reference-study.md
  - Conventions: conventions.md
  - Experiments:
      - Inverse kinematics: experiments/ik.md
      - Joint-space tracking: experiments/joint-space.md
      - Resolved-rate control: experiments/resolved-rate.md
      - Impedance control: experiments/impedance.md
      - Compliance (push): experiments/impedance-push.md
      - Full-pose control: experiments/pose-control.md
  - Watching runs (replay, live, video): watching.md
  - Engines (PyBullet, MuJoCo): engines.md
  - From simulation to your FR3: real-robot.md
  - Parameter sweeps: sweeps.md
  - Fast runs (the compiled loop): compiled-loop.md
  - Your own components: own-components.md
  - Library API: api.md
  - API reference: reference.md
  - Benchmarks: benchmarks.md
  - Mutation testing: mutation-testing.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - pymdownx.arithmatex:
      generic: true
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
exclude_docs: |
  make_figures.py
  claims.py
  measured/
