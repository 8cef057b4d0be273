# A CPU profile that trains long enough for the Table I comparison to mean something:
# about 2 hours for all 11 rows on 2 cores (87x65 inputs, a subset of the training pairs).
#
#   steerfuse params --params profiles/bench.yaml --out params.yaml && dvc repro
#   steerfuse train --variant ours --params profiles/bench.yaml      # or one row by hand
extends: ../params.yaml

extract:
  downscale: 4                # 87x65

train:
  epochs: 12
  batch_size: 16
  max_train_pairs: 1200
  bn_recalibration_pairs: 128
  progress: lines

tracking:
  experiment: table1-bench
