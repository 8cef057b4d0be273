# DAgger: the row `dagger.variant` learns with the expert in the loop. Round 0 is behaviour
# cloning on the main pipeline's bags (`sequences`); round k drives round k-1's exported
# model on `dagger.layouts` with the expert labelling every tick (beta-mixed), trains on the
# aggregate (original + every recording so far), exports it and drives the closed-loop set
# (`drive.tracks`). The `dagger:` settings are in the main params.yaml; override them here.
#
#   dvc repro pipelines/dagger/dvc.yaml      # after the main pipeline's simulate stages
#   steerfuse dagger --params pipelines/dagger/params.yaml
extends: ../../params.yaml

paths:
  bags: data/bags                     # the main pipeline's recordings (read by DVC here too)
  metrics: pipelines/dagger/metrics   # dagger.json: every round's closed-loop completion
  plots: pipelines/dagger/plots

dagger:
  out_dir: pipelines/dagger/out    # bc/ and rounds/roundK/ (restated for DVC's templating)

tracking:
  experiment: dagger
