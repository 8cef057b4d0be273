# The robustness study: every trained fused row of Table I (the main pipeline's models,
# chosen on the validation split) evaluated on the test bags under calibration error applied
# at evaluation time, and under sensor dropout. The grid is the main params.yaml's
# `robustness:` section. steerfuse reads this file on top of the main params.yaml
# (`extends`); DVC reads the keys written here.
#
#   dvc repro pipelines/robustness/dvc.yaml     # trains the rows first if the main pipeline has not
#   steerfuse robustness --variant ours --params pipelines/robustness/params.yaml   # one row
extends: ../../params.yaml

paths:
  bags: data/bags
  dataset: data/dataset                    # the main pipeline's
  models: models                           # the main pipeline's trained rows
  metrics: pipelines/robustness/metrics    # metrics/robustness/NAME.json
  plots: pipelines/robustness/plots
  reports: reports                         # reports/robustness.{md,csv,png}

tracking:
  experiment: robustness

train:
  seeds: [0]        # as the main params.yaml (DVC reads it here): the first seed's run is studied

study:
  kind: robustness
  title: "Robustness: test RMSE under LiDAR-camera calibration error and sensor dropout"
  variants: [output, ramnet, fpn, efnet, drfuser, cmx, renet, safusion, ours]
