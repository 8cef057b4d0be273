# The latent-rank ablation (paper Table II): `ours` with its fusion block's rank r in
# {2, 4, 8, 16, 32}, on the main pipeline's dataset. steerfuse reads this file on top of the
# main params.yaml (`extends`); DVC reads the keys written here (paths, study).
#
#   dvc repro pipelines/ablation-latent/dvc.yaml      # or: dvc repro -R pipelines
#   steerfuse train --run r16 --params pipelines/ablation-latent/params.yaml   # one run
extends: ../../params.yaml

paths:
  bags: data/bags
  dataset: data/dataset                      # the main pipeline's
  models: pipelines/ablation-latent/models   # models/RUN/
  metrics: pipelines/ablation-latent/metrics # metrics/RUN.json
  plots: pipelines/ablation-latent/plots
  reports: reports                           # reports/ablation-latent.{md,csv,png}

tracking:
  experiment: ablation-latent
  log_checkpoint: false

# The study's own recipe, shared by its runs (about 3 minutes a run on 2 cores): every
# training pair for 6 epochs, no dropout, learning rate 3e-4. Under the paper's 0.75 dropout
# a few hundred CPU steps only learn the mean angle (profiles/bench.yaml), and every rank
# would tie. At the main pipeline's 1e-3, r = 16 on the default data trained (loss 38 -> 4.5)
# but its eval-mode predictions on the validation pairs blew up from epoch 2 on (val RMSE
# 21-290 deg; best epoch 1, test 6.07 deg, EVA 0); at 3e-4: best epoch 4, test 2.44, EVA
# 0.83 (measured once, seed 0). BN statistics re-estimated before validation
# (train.bn_recalibration_pairs) made it worse (val 178-2475 deg).
model:
  encoder_dropout: 0.0
  fusion_dropout: 0.0
  decoder_dropout: 0.0
train:
  seeds: [0]                # one run per study run and seed (RUN@sSEED); DVC reads it here
  epochs: 6
  max_train_pairs: 0
  bn_momentum: 0.1          # ~50 steps an epoch: PyTorch's default (the reference's) suffices
  optimiser:
    lr: 0.0003

study:
  kind: latent
  title: "Table II: latent rank r of the fusion block (ours)"
  reference: r16   # each run's test RMSE against the paper's rank's (paired bootstrap, `report:`)
  runs:
    r2: {variant: ours, label: "r = 2", set: {model.latent_rank: 2}}
    r4: {variant: ours, label: "r = 4", set: {model.latent_rank: 4}}
    r8: {variant: ours, label: "r = 8", set: {model.latent_rank: 8}}
    r16: {variant: ours, label: "r = 16 (paper)", set: {model.latent_rank: 16}}
    r32: {variant: ours, label: "r = 32", set: {model.latent_rank: 32}}
