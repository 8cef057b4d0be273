"""MLflow for exports: the ONNX model into the row's run, registered with an alias.

Runs are opened by `steerfuse.tracking.runs`; the ONNX flavour's `log_model`
needs MLflow's fluent API, so the tracked run is made the active one for that call only.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.tracking.runs import URI_ENV, link_local_copy, open_run

# what the logged model needs to be served (skips MLflow's slow requirement inference)
PIP_REQUIREMENTS = ["onnx", "onnxruntime", "numpy"]
ONNX_ARTIFACT = "model.onnx"  # the ONNX flavour's file inside the logged model


def registered_name(experiment: str, variant: str) -> str:
    return f"steerfuse-{experiment}-{variant}"


@contextlib.contextmanager
def active_run(uri: str, run_id: str) -> Iterator[None]:
    """Make `run_id` MLflow's active run at `uri` for the duration; restores the URI after.

    `mlflow.set_tracking_uri` also sets `MLFLOW_TRACKING_URI` in the environment, which
    `steerfuse.tracking.runs` reads first: it is put back as it was, or later runs in this
    process would go to MLflow's default store in the current folder.
    """
    import mlflow

    previous = mlflow.get_tracking_uri()
    previous_env = os.environ.get(URI_ENV)
    mlflow.set_tracking_uri(uri)
    try:
        with mlflow.start_run(run_id=run_id):
            yield
    finally:
        mlflow.set_tracking_uri(previous)
        if previous_env is None:
            os.environ.pop(URI_ENV, None)
        else:
            os.environ[URI_ENV] = previous_env


def log_export(
    run: Any,
    *,
    variant: str,
    experiment: str,
    onnx_path: Path,
    report_path: Path,
    metrics: Mapping[str, float],
    int8_path: Path | None,
    register: bool,
    alias: str,
    example: Mapping[str, Any],
    prediction: Any,
) -> dict[str, Any]:
    """Log the model (CPU provider), the report and the figures to `run` (a TrackedRun)."""
    import mlflow
    import mlflow.onnx
    import onnx
    from mlflow.exceptions import MlflowException
    from mlflow.models import infer_signature

    name = registered_name(experiment, variant) if register else None
    try:
        model = onnx.load(str(onnx_path))
        signature = infer_signature(dict(example), prediction)
        with active_run(run.uri, run.run_id):
            info = mlflow.onnx.log_model(
                model,
                name="onnx",
                onnx_execution_providers=["CPUExecutionProvider"],
                registered_model_name=name,
                signature=signature,
                pip_requirements=PIP_REQUIREMENTS,
                save_as_external_data=False,
                metadata={"steerfuse_variant": variant},
            )
        del model
        # the logged model's file holds the export's bytes: one inode, not a 2 GB copy
        location = run.client.get_logged_model(info.model_id).artifact_location
        linked = link_local_copy(location, ONNX_ARTIFACT, onnx_path)
        run.log_metrics(metrics)
        run.log_artifact(report_path, "export")
        if int8_path is not None:
            run.log_file(int8_path, "export")
        out: dict[str, Any] = {"run_id": run.run_id, "model_uri": info.model_uri}
        out["model_file_linked"] = linked
        if name is not None:
            version = info.registered_model_version
            run.client.set_registered_model_alias(name, alias, version)
            out.update({"registered_model": name, "version": int(version), "alias": alias})
        return out
    except MlflowException as exc:
        raise SteerfuseError(f"MLflow ({run.uri}): {str(exc).splitlines()[0]}") from None


@contextlib.contextmanager
def named_copies(files: Mapping[str, Path]) -> Iterator[dict[str, Path]]:
    """Hard links (or copies) of temporary outputs under their final names, for MLflow."""
    with tempfile.TemporaryDirectory(prefix="steerfuse-export-") as tmp:
        out = {}
        for name, path in files.items():
            dest = Path(tmp) / name
            try:
                os.link(path, dest)
            except OSError:
                shutil.copyfile(path, dest)
            out[name] = dest
        yield out


def log_export_run(
    params: Params,
    variant: str,
    *,
    run_id: str | None,
    files: Mapping[str, Path],
    onnx: str,
    report: str,
    int8: str | None,
    metrics: Mapping[str, float],
    example: Mapping[str, Any],
    prediction: Any,
    root: str | Path,
) -> dict[str, Any]:
    """Log an export (`files`: final name -> temporary path) to the row's run `run_id`.

    The run is opened only now: a failed export leaves the training run alone.
    """
    ex = params.export
    with (
        open_run(params, variant, stage="export", run_id=run_id, root=root) as run,
        named_copies(files) as named,
    ):
        return log_export(
            run,
            variant=variant,
            experiment=params.tracking.experiment,
            onnx_path=named[onnx],
            report_path=named[report],
            metrics=metrics,
            int8_path=named[int8] if int8 is not None else None,
            register=ex.register,
            alias=ex.alias,
            example=example,
            prediction=prediction,
        )
