# The paper's setting (Zhou et al., ICRA 2025) for a GPU: the sensor's full 346x260
# resolution, 200 epochs, batch 64, every training pair, the Table I recipe unchanged;
# seven recordings of ~100 s (the paper: 7 bags, 27,452 pairs, 5 for training, 2 for test).
#
#   dvc exp run --temp -n paper $(steerfuse params --params profiles/paper.yaml --dvc-set)
#                                    # the whole pipeline as a DVC experiment: params.yaml
#                                    # stays as committed (docs/guides/experiments.md)
#   steerfuse train --variant ours --params profiles/paper.yaml      # or one row by hand
#
# Several GPUs: train.compute.devices: N with strategy: ddp (and nodes: M on a cluster).
extends: ../params.yaml

sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 100.0, track: oval}
  - {name: seq02_lshape, split: train, seed: 102, duration_s: 100.0, track: lshape}
  - {name: seq03_random, split: train, seed: 103, duration_s: 100.0, track: random}
  - {name: seq04_chicane, split: train, seed: 104, duration_s: 100.0, track: chicane}
  - {name: seq05_random, split: train, seed: 105, duration_s: 100.0, track: random}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 100.0, track: hall}
  - {name: seq07_random, split: test, seed: 107, duration_s: 100.0, track: random}

extract:
  downscale: 1                # 346x260

model:                        # the reference network's dropout and BatchNorm epsilon
  encoder_dropout: 0.75
  fusion_dropout: 0.75
  decoder_dropout: 0.5
  bn_eps: 1.0e-5                # torchvision's (the reference's trunks); params.yaml: 1e-2

train:
  epochs: 200
  batch_size: 64
  eval_batch_size: 128
  max_train_pairs: 0          # every training pair
  bn_momentum: 0.1            # PyTorch's, as in the reference
  rows:                       # the paper's one recipe for every row: params.yaml's per-row
    ours: {lr: null, why: ""}     # learning rates are for its 40-step CPU runs
    efnet: {lr: null, why: ""}
    safusion: {lr: null, why: ""}
    renet: {lr: null, why: ""}
    ramnet: {epochs: null, why: ""}
  normalisation:
    stats_pairs: 1024
  compute:
    accelerator: gpu
    devices: 1
    strategy: auto
    num_workers: 8
    threads: 8                # torch intra-op threads per process (fixed: repeatable rounding)
  progress: lines

tracking:
  experiment: table1-paper
