"""MLflow, behind one package: nothing else in steerfuse imports `mlflow`.

- `runs`: the tracking URI, opening/re-opening a row's run (`open_run`), what every run
  records (`run_params`), the dataset input, the UI links; `epoch_logger` for Lightning.
- `models`: the exported ONNX model into the row's run, registered with an alias.
- `bench`: `steerfuse bench runtime`'s figures into the exported model's run.

Importing this package is cheap (no mlflow, torch or Lightning at module level): the car's
base install imports it through `steerfuse bench runtime`.
"""

from steerfuse.tracking.runs import (
    ADHOC_STAGES,
    DATASET_CONTEXT_TAG,
    DIGEST_CHARS,
    EXPERIMENT_KIND,
    EXPERIMENT_KIND_TAG,
    PACKAGES,
    PIPELINE_ENV,
    URI_ENV,
    TrackedRun,
    artifact_location,
    comparison_url,
    dataset_entity,
    epoch_logger,
    flatten,
    git_remote,
    git_state,
    link_local_copy,
    mark_experiment_kind,
    open_run,
    package_versions,
    pipeline_stage,
    run_experiment,
    run_params,
    source_tags,
    tracking_uri,
)

__all__ = [
    "ADHOC_STAGES",
    "DATASET_CONTEXT_TAG",
    "DIGEST_CHARS",
    "EXPERIMENT_KIND",
    "EXPERIMENT_KIND_TAG",
    "PACKAGES",
    "PIPELINE_ENV",
    "URI_ENV",
    "TrackedRun",
    "artifact_location",
    "comparison_url",
    "dataset_entity",
    "epoch_logger",
    "flatten",
    "git_remote",
    "git_state",
    "link_local_copy",
    "mark_experiment_kind",
    "open_run",
    "package_versions",
    "pipeline_stage",
    "run_experiment",
    "run_params",
    "source_tags",
    "tracking_uri",
]
