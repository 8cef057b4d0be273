# The resolution study: what each input resolution costs in accuracy and buys in
# end-to-end FPS on the car's CPU. `ours` at 87x65 (downscale 4), 173x130 (2) and the paper's
# 346x260 (1), each through the ordinary subcommands with its own parameter file
# (study.resolutions), sharing these bags and this recipe. steerfuse reads this file on top of
# the bench profile (`extends`); DVC reads the keys written here.
#
#   dvc repro pipelines/deploy/dvc.yaml
#   steerfuse report --params pipelines/deploy/params.yaml     # the report alone
#
# Recipe, sized to the study's 30-minute training budget on 2 cores: the bench profile's
# data (seven 20 s recordings) and batch 16, but 96 steps (768 pairs an epoch, 2 epochs) at
# every resolution, so that the three points differ by resolution only. The bench recipe's
# 350 steps do not fit: a step costs ~0.6 s at 87x65 on 2 idle cores (profiles/bench.yaml:
# ~8.7 s for all 11 rows), and convolution cost grows with the pixels, x4 at 173x130 and
# x16 at 346x260 (~10 s), so 96 steps are ~21 min of training plus evaluation, export and
# benchmark (projected, not measured idle: `steerfuse bench train --variants ours --params
# pipelines/deploy/ds1.yaml` re-measures it; on 18 Dec 2026 at load average ~11 one 87x65
# step took 42.8 s on the shared 2 cores, which says nothing about an idle machine).
extends: ../../profiles/bench.yaml

paths:
  bags: pipelines/deploy/bags
  reports: reports                 # reports/deploy.{md,csv,png}

sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 20.0, track: oval}
  - {name: seq02_lshape, split: train, seed: 102, duration_s: 20.0, track: lshape}
  - {name: seq03_random, split: train, seed: 103, duration_s: 20.0, track: random}
  - {name: seq04_chicane, split: train, seed: 104, duration_s: 20.0, track: chicane}
  - {name: seq05_random, split: train, seed: 105, duration_s: 20.0, track: random}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 20.0, track: hall}
  - {name: seq07_random, split: test, seed: 107, duration_s: 20.0, track: random}

train:
  seeds: [0]
  epochs: 2
  batch_size: 16
  max_train_pairs: 768      # 48 steps an epoch: 96 steps per resolution (see above)

export:
  register: false

tracking:
  experiment: deploy
  log_checkpoint: false

study:
  kind: deploy
  title: "Resolution study: test accuracy against end-to-end FPS (ours)"
  variants: [ours]
  resolutions:              # name -> that resolution's parameter file
    ds4: pipelines/deploy/ds4.yaml
    ds2: pipelines/deploy/ds2.yaml
    ds1: pipelines/deploy/ds1.yaml
