# The steerfuse docs: `make docs` (mkdocs build --strict: a broken link or anchor fails it).
# Reference and results pages are written at build time by docs/hooks/generate.py from the
# argparse parsers, the config dataclasses + params.yaml, and the pipelines' reports.
site_name: steerfuse
site_description: LiDAR + event-camera steering prediction for F1tenth cars, bags to the car
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generate.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Guides:
      - Quickstart: guides/quickstart.md
      - Your own bags: guides/own-bags.md
      - Profiles and experiments: guides/experiments.md
      - Export and the car: guides/car.md
      - Studies: guides/studies.md
      - Design: guides/design.md
      - Tracks: guides/tracks.md
      - Simulator: guides/simulator.md
      - Closed loop: guides/closed-loop.md
      - The ROS node: guides/node.md
      - Foxglove: guides/foxglove.md
      - Experiment tracking: guides/tracking.md
      - Training: guides/training.md
      - DAgger: guides/dagger.md
  - Reference:
      - reference/index.md
      - Commands: reference/cli.md
      - Parameters: reference/params.md
  - Results:
      - results/index.md
      - Table I: results/table1.md
      - Closed loop: results/closed-loop.md
      - Resolution and deployment: results/deploy.md
      - Latent rank (Table II): results/ablation-latent.md
      - Components (Table III): results/ablation-components.md
      - Robustness: results/robustness.md
      - Runtime benchmarks: results/benchmarks.md
