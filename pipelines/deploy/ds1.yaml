# One resolution of the deploy study (see params.yaml here): downscale 1, its own folders.
extends: params.yaml

extract:
  downscale: 1
paths:
  dataset: pipelines/deploy/ds1/dataset
  models: pipelines/deploy/ds1/models
  metrics: pipelines/deploy/ds1/metrics
  plots: pipelines/deploy/ds1/plots
export:
  out_dir: pipelines/deploy/ds1/exports
