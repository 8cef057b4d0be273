# A CPU profile that trains long enough for the Table I comparison to mean something, in
# about 2 hours on 2 cores (projected from `steerfuse bench train`; see below): 87x65 inputs,
# seven 30 s recordings (~4,600 training / ~800 validation / ~2,100 test pairs), 2,000
# training pairs per epoch, 4 epochs, every row.
#
# One deliberate departure from the paper's recipe: no dropout. The reference network drops
# 75% of the activations after the stem, after every EfficientNet stage and after pooling;
# trained from scratch for a few hundred steps it only learns the mean angle, and its
# eval-mode output does not depend on the input (BatchNorm statistics collected under that
# dropout; see steerfuse/training/batchnorm.py). Measured on 87x65 simulated pairs, 130
# steps: LiDAR-only with p = 0.75 -> val EVA 0.00, with p = 0 -> val EVA 0.92, test 0.93.
# The paper's regime, 200 epochs with p = 0.75, is profiles/paper.yaml.
#
#   steerfuse params --params profiles/bench.yaml --out params.yaml && dvc repro
#   steerfuse train --variant ours --params profiles/bench.yaml      # or one row by hand
#   steerfuse bench train --params profiles/bench.yaml               # re-project on this machine
#
# Projection on 2 idle cores (per-step and per-pair costs measured at 87x65, batch 16):
# ~22 min per epoch for all 11 rows (RAMNet alone ~8 min), ~12 min of simulation,
# ~6 min of final evaluation, ~5 min of process start-up: ~1 h 50 min.
extends: ../params.yaml

sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 30.0, track: oval}
  - {name: seq02_lshape, split: train, seed: 102, duration_s: 30.0, track: lshape}
  - {name: seq03_random, split: train, seed: 103, duration_s: 30.0, track: random}
  - {name: seq04_chicane, split: train, seed: 104, duration_s: 30.0, track: chicane}
  - {name: seq05_random, split: train, seed: 105, duration_s: 30.0, track: random}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 30.0, track: hall}
  - {name: seq07_random, split: test, seed: 107, duration_s: 30.0, track: random}

extract:
  downscale: 4                # 87x65

model:
  encoder_dropout: 0.0
  fusion_dropout: 0.0
  decoder_dropout: 0.0

train:
  bn_momentum: 0.1            # 125 steps an epoch: PyTorch's default suffices
  epochs: 4
  batch_size: 16
  max_train_pairs: 2000
  progress: lines

tracking:
  experiment: table1-bench
