# The component ablation (paper Table III): from a ResNet backbone with plain concatenation
# and no KL term, to EfficientNet-B0, + the KL term, + the fusion block (= ours). "No fusion"
# is the `concat` network: the two pooled features concatenated, then a 1x1 conv 2C -> C.
# steerfuse reads this file on top of the main params.yaml (`extends`); DVC reads the keys
# written here.
#
#   dvc repro pipelines/ablation-components/dvc.yaml      # or: dvc repro -R pipelines
#   steerfuse train --run effnet_kl --params pipelines/ablation-components/params.yaml
extends: ../../params.yaml

paths:
  bags: data/bags
  dataset: data/dataset
  models: pipelines/ablation-components/models
  metrics: pipelines/ablation-components/metrics
  plots: pipelines/ablation-components/plots
  reports: reports                           # reports/ablation-components.{md,csv,png}

tracking:
  experiment: ablation-components
  log_checkpoint: false

# The study's recipe, shared by its runs: the latent study's (pipelines/ablation-latent/
# params.yaml), so that "+ fusion block" and that study's r = 16 are one configuration, as
# the paper's Tables II and III share that row. At lr 1e-3 it diverged in eval mode (best
# epoch 1, test RMSE 6.07 deg, EVA 0) while the three concat rows reached 1.28-1.42.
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
  kind: components
  title: "Table III: components (backbone, KL term, fusion block)"
  reference: effnet_kl_fusion   # each run's test RMSE against the paper's full model's (paired bootstrap, `report:`)
  runs:
    resnet:
      variant: concat
      label: "ResNet-18, no KL, no fusion"
      set: {model.backbone: resnet18, train.kl_weight: 0.0}
    effnet:
      variant: concat
      label: "EfficientNet-B0, no KL, no fusion"
      set: {train.kl_weight: 0.0}
    effnet_kl:
      variant: concat
      label: "+ KL"
      set: {train.kl_weight: 0.25}
    effnet_kl_fusion:
      variant: ours
      label: "+ fusion block (ours)"
      set: {train.kl_weight: 0.25}
