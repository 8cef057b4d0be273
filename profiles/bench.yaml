# A CPU profile that trains long enough for the Table I comparison to mean something, in
# about 1.5 hours on 2 cores: 87x65 inputs, seven 20 s recordings (~2,900 training / ~500
# validation / ~1,300 test pairs), 1,400 training pairs per epoch, 4 epochs (350 steps of
# 16), every row.
#
# Why 350 steps: after the default's 40 steps the eval-mode networks with multiplicative
# fusion (ours, RENet) still amplify test inputs unlike their training batches (test RMSE
# 25 and 2e7 deg); measured on the default data, `ours` is stable from ~140 steps on
# (test RMSE 1.7 deg, EVA 0.90), and the component ablation's 300-420 steps learn on every
# configuration.
#
# One deliberate departure from the paper's recipe: no dropout. The reference network drops
# 75% of the activations after the stem, after every EfficientNet stage and after pooling;
# trained from scratch for a few hundred steps it only learns the mean angle, and its
# eval-mode output does not depend on the input (BatchNorm statistics collected under that
# dropout; see steerfuse/training/batchnorm.py). Measured on 87x65 simulated pairs, 130
# steps: LiDAR-only with p = 0.75 -> val EVA 0.00, with p = 0 -> val EVA 0.92, test 0.93.
# The paper's regime, 200 epochs with p = 0.75, is profiles/paper.yaml.
#
#   dvc exp run --temp -n bench $(steerfuse params --params profiles/bench.yaml --dvc-set)
#                                    # the whole pipeline as a DVC experiment: params.yaml
#                                    # stays as committed (docs/guides/experiments.md)
#   steerfuse train --variant ours --params profiles/bench.yaml      # or one row by hand
#   steerfuse bench train --params profiles/bench.yaml               # re-project on this machine
#
# Projection on 2 idle cores (`steerfuse bench train`, 87x65, batch 16): one step of all 11
# rows ~8.7 s (RAMNet 2.0 s, SAFusion 1.7 s) -> ~51 min of training, ~9 min of validation and
# evaluation, ~4 min of simulation, ~15 min of export, benchmark and process start-up.
extends: ../params.yaml

sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 20.0, track: oval}
  - {name: seq02_lshape, split: train, seed: 102, duration_s: 20.0, track: lshape}
  - {name: seq03_random, split: train, seed: 103, duration_s: 20.0, track: random}
  - {name: seq04_chicane, split: train, seed: 104, duration_s: 20.0, track: chicane}
  - {name: seq05_random, split: train, seed: 105, duration_s: 20.0, track: random}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 20.0, track: hall}
  - {name: seq07_random, split: test, seed: 107, duration_s: 20.0, track: random}

extract:
  downscale: 4                # 87x65

model:
  encoder_dropout: 0.0
  fusion_dropout: 0.0
  decoder_dropout: 0.0

train:
  bn_momentum: 0.1            # 88 steps an epoch: PyTorch's default suffices
  epochs: 4
  batch_size: 16
  max_train_pairs: 1400
  rows:
    ramnet: {epochs: null, why: ""}   # params.yaml's one epoch is for the 25-minute default
  progress: lines

tracking:
  experiment: table1-bench

robustness:
  max_test_pairs: 400         # of ~1,330: the study's 26 points x 9 rows within ~30 minutes
