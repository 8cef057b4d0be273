# RENet's block as the paper writes it (raw products a0*b0, a4*b4), for the before/after
# perturbation study: `steerfuse perturb --variants renet --params profiles/renet-raw.yaml`.
# As a DVC experiment of the whole pipeline:
#   dvc exp run --temp -n renet-raw $(steerfuse params --params profiles/renet-raw.yaml --dvc-set)
extends: ../params.yaml
model:
  renet_normalised_products: false
