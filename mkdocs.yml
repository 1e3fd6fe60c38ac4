site_name: kinodyn
site_description: Kinematics, dynamics and control of the Franka Panda (Pinocchio + PyBullet)
docs_dir: docs
strict: true
theme:
  name: readthedocs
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
  - Parameter sweeps: sweeps.md
  - Your own components: own-components.md
  - Library API: api.md
  - Benchmarks: benchmarks.md
exclude_docs: |
  make_figures.py
