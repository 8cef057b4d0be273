# One resolution of the deploy study (see params.yaml here): downscale 4, its own folders.
extends: params.yaml

extract:
  downscale: 4
paths:
  dataset: pipelines/deploy/ds4/dataset
  models: pipelines/deploy/ds4/models
  metrics: pipelines/deploy/ds4/metrics
  plots: pipelines/deploy/ds4/plots
export:
  out_dir: pipelines/deploy/ds4/exports
