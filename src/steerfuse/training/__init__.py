"""Training, evaluation and tracking of the Table I rows (Lightning + torchmetrics + MLflow).

Public entry points:

- `train_variant(params, variant, *, root=".") -> TrainSummary | None` (`steerfuse train`)
- `evaluate_variant(params, variant, *, root=".") -> dict` (`steerfuse evaluate`)
- `load_trained(model_dir) -> TrainedModel` — the one way to load `models/NAME/`
- `SteeringModule`, `PairsDataModule`, `steering_loss`, `symmetric_kl`, `flip_pairs`,
  `steering_metrics` for the pieces.

Normalisation itself is `steerfuse.preprocess.normalise` (numpy; the car runs it too).
"""

from steerfuse.training.checkpoint import TrainedModel, load_trained

__all__ = ["TrainedModel", "load_trained"]
