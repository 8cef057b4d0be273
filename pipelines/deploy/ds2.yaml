# One resolution of the deploy study (see params.yaml here): downscale 2, its own folders.
extends: params.yaml

extract:
  downscale: 2
paths:
  dataset: pipelines/deploy/ds2/dataset
  models: pipelines/deploy/ds2/models
  metrics: pipelines/deploy/ds2/metrics
  plots: pipelines/deploy/ds2/plots
export:
  out_dir: pipelines/deploy/ds2/exports
