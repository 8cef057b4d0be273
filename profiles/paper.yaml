# The paper's setting (Zhou et al., ICRA 2025) for a GPU: the sensor's full 346x260
# resolution, 200 epochs, batch 64, the Table I recipe unchanged.
#
#   steerfuse train --variant ours --params profiles/paper.yaml      # one row
#   steerfuse params --params profiles/paper.yaml --out params.yaml   # the whole pipeline:
#   dvc repro                                                         #   (git checkout params.yaml to go back)
#
# Several GPUs: train.compute.devices: N, strategy: ddp (nodes: M on a cluster).
extends: ../params.yaml

extract:
  downscale: 1                # 346x260

train:
  epochs: 200
  batch_size: 64
  eval_batch_size: 128
  max_train_pairs: 0          # every training pair
  bn_recalibration_pairs: 512
  normalisation:
    stats_pairs: 1024
  compute:
    accelerator: gpu
    devices: 1
    strategy: auto
    num_workers: 8
    threads: 0
  progress: lines

tracking:
  experiment: table1-paper
