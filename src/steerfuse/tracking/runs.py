"""MLflow: the one place where runs are opened, named and tagged, and what every run records.

One run per Table I row per pipeline execution, in an experiment named after the pipeline
(`tracking.experiment`). `steerfuse train` opens the run and records its id beside the
checkpoint; `steerfuse evaluate` re-opens that same run to add the test metrics and plots,
and an interrupted training resumed later continues its run.

The tracking URI is `MLFLOW_TRACKING_URI` when set, else `tracking.uri` (default
`sqlite:///mlflow.db`, a relative sqlite path taken from the repository root).

Ad-hoc runs stay out of the comparison: a `drive`, `bench runtime` or `export` typed by hand
(not a stage of `dvc repro` / `dvc exp run`, which set `DVC_STAGE` for every command they
run) that would open a new run opens it in `tracking.adhoc_experiment`, so the pipeline's
experiment holds one run per row and seed. One that finds its model's run (an export of a
trained row, a benchmark of an exported model) still logs into that run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import filecmp
import os
import subprocess
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from steerfuse.config import Params, TrackingParams

URI_ENV = "MLFLOW_TRACKING_URI"
# set by DVC (`dvc repro`, `dvc exp run`) to the stage's name for every command it runs
PIPELINE_ENV = "DVC_STAGE"
# stages that are also run by hand: outside the pipeline their new runs are ad-hoc
ADHOC_STAGES = ("drive", "benchmark", "export")
PACKAGES = ("steerfuse", "torch", "torchvision", "lightning", "torchmetrics", "numpy", "mlflow")
_SQLITE = "sqlite:///"
# MLflow's own tag names, so that its UI shows them in their usual places
_TAG_COMMIT = "mlflow.source.git.commit"
_TAG_RUN_NAME = "mlflow.runName"
_TAG_SOURCE_NAME = "mlflow.source.name"
_TAG_SOURCE_TYPE = "mlflow.source.type"
_TAG_REPO_URL = "mlflow.source.git.repoURL"
# MLflow 3's UI opens an experiment of this kind on its runs table (not the GenAI pages);
# the key and value are those its UI writes when a user picks "Machine learning"
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"
DATASET_CONTEXT_TAG = "mlflow.data.context"
DIGEST_CHARS = 16  # of the sha256 (MLflow stores at most 36 characters; its own use 8)


def tracking_uri(cfg: TrackingParams, root: str | Path = ".") -> str:
    """`MLFLOW_TRACKING_URI`, else `cfg.uri` with a relative sqlite path anchored at `root`."""
    uri = os.environ.get(URI_ENV) or cfg.uri
    if uri.startswith(_SQLITE):
        db = uri[len(_SQLITE) :]
        if db and not db.startswith("/") and db != ":memory:":
            uri = _SQLITE + str((Path(root) / db).resolve())
    return uri


def _git(root: str | Path, *args: str) -> str:
    """stdout of `git -C root ARGS` (raises OSError / SubprocessError on failure)."""
    return subprocess.run(
        ["git", "-C", str(root), *args], capture_output=True, text=True, check=True, timeout=30
    ).stdout


def git_state(root: str | Path = ".") -> tuple[str, bool]:
    """(commit, dirty) of the checkout holding `root`; ("unknown", False) outside git."""
    try:
        commit = _git(root, "rev-parse", "HEAD").strip()
        status = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown", False
    return commit or "unknown", bool(status.strip())


def git_remote(root: str | Path = ".") -> str | None:
    """The `origin` remote's URL of the checkout holding `root`, or None."""
    try:
        url = _git(root, "remote", "get-url", "origin").strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return url or None


def source_tags(root: str | Path, stage: str) -> dict[str, str]:
    """MLflow's standard source tags: the command that ran, and the commit it ran from."""
    commit, _ = git_state(root)
    tags = {_TAG_SOURCE_NAME: f"steerfuse {stage}", _TAG_SOURCE_TYPE: "LOCAL", _TAG_COMMIT: commit}
    url = git_remote(root)
    if url:
        tags[_TAG_REPO_URL] = url
    return tags


def package_versions() -> dict[str, str]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions


def flatten(prefix: str, value: Any) -> dict[str, str]:
    """Nested dataclasses / mappings → {"a.b.c": "value"} (MLflow params are flat strings)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        out: dict[str, str] = {}
        for key, item in value.items():
            out.update(flatten(f"{prefix}.{key}" if prefix else str(key), item))
        return out
    if isinstance(value, list | tuple):
        value = ",".join(str(v) for v in value)
    return {prefix: str(value)}


def run_params(
    params: Params,
    variant: str,
    *,
    dataset_hash: str,
    root: str | Path = ".",
    name: str | None = None,
) -> dict[str, str]:
    """Everything a run records as parameters: every hyperparameter, the row, the data, the code."""
    commit, dirty = git_state(root)
    out = {"variant": variant, "dataset.manifest_sha256": dataset_hash, "git.commit": commit}
    if name and name != variant:
        out["study.run"] = name
    out["git.dirty"] = str(dirty)
    for section in ("train", "model", "extract"):
        out.update(flatten(section, getattr(params, section)))
    out.update({f"version.{k}": v for k, v in package_versions().items()})
    return out


class TrackedRun:
    """An open MLflow run (thin wrapper over MlflowClient, so nothing relies on global state)."""

    def __init__(self, client: Any, run_id: str, experiment: str, uri: str) -> None:
        self.client = client
        self.run_id = run_id
        self.experiment = experiment
        self.uri = uri

    def log_params(self, values: Mapping[str, Any]) -> None:
        """Log parameters not logged yet (MLflow parameters cannot change once set)."""
        from mlflow.entities import Param

        have = self.client.get_run(self.run_id).data.params
        new = [Param(k, str(v)) for k, v in values.items() if k not in have]
        for i in range(0, len(new), 100):  # MLflow accepts at most 100 params per batch
            self.client.log_batch(self.run_id, params=new[i : i + 100])

    def log_metrics(self, values: Mapping[str, float], step: int | None = None) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = [
            Metric(k, float(v), now, step if step is not None else 0) for k, v in values.items()
        ]
        for i in range(0, len(metrics), 1000):
            self.client.log_batch(self.run_id, metrics=metrics[i : i + 1000])

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        for k, v in tags.items():
            self.client.set_tag(self.run_id, k, str(v))

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        self.client.log_artifact(self.run_id, str(path), artifact_path)

    def log_file(self, path: str | Path, artifact_path: str | None = None) -> bool:
        """`log_artifact`, then, on a local artifact store, the stored copy replaced by a hard
        link to `path` (the DVC output): the same bytes in the UI, no second copy on disk.

        Returns whether it is a link (False on a server, or another file system)."""
        self.log_artifact(path, artifact_path)
        name = Path(path).name
        rel = f"{artifact_path}/{name}" if artifact_path else name
        return link_local_copy(self.client.get_run(self.run_id).info.artifact_uri, rel, path)

    def log_dataset(self, dataset: str | Path, manifest_sha256: str, context: str) -> None:
        """The extracted dataset as the run's MLflow dataset input (the UI's Dataset column).

        Digest: the manifest's sha256 (its first 16 hex digits, as MLflow keeps digests short; the whole hash is the
        `dataset.manifest_sha256` parameter); source: the bags it was extracted from.
        """
        from mlflow.entities import DatasetInput, InputTag

        entity = dataset_entity(dataset, manifest_sha256)
        tags = [InputTag(DATASET_CONTEXT_TAG, context)]
        self.client.log_inputs(self.run_id, datasets=[DatasetInput(entity, tags)])


def link_local_copy(artifact_uri: str, relative: str, source: str | Path) -> bool:
    """Replace the artifact `relative` under a local `artifact_uri` by a hard link to
    `source` when both hold the same bytes; True if it is (now) a link.

    MLflow copies every artifact; a checkpoint or an ONNX model of RAMNet is 2 GB, already
    kept by DVC. Files are never rewritten in place (DVC's outputs are replaced by a rename,
    and DVC keeps its cached files read-only), so a shared inode is safe. A server
    (`mlflow-artifacts:`, `s3:`, ...) keeps its copy.
    """
    parsed = urllib.parse.urlparse(artifact_uri)
    if parsed.scheme not in ("", "file"):
        return False
    dest = Path(urllib.request.url2pathname(parsed.path)) / relative
    source = Path(source)
    if not dest.is_file() or dest.stat().st_size != source.stat().st_size:
        return False
    if os.path.samefile(dest, source):
        return True
    if not filecmp.cmp(dest, source, shallow=False):
        return False
    tmp = dest.with_name(f".{dest.name}.link")
    try:
        os.link(source, tmp)
    except OSError:  # another file system, or no hard links there
        return False
    os.replace(tmp, dest)
    return True


def dataset_entity(dataset: str | Path, manifest_sha256: str):
    """An MLflow dataset entity for an extracted dataset folder (see `TrackedRun.log_dataset`).

    Source: the folder holding the bags (their common folder when there are several), its
    profile the bags and the pairs of each split, read from the dataset's manifest.
    """
    import json

    from mlflow.entities import Dataset

    folder = Path(dataset).resolve()
    manifest = json.loads((folder / "manifest.json").read_text())
    bags = [str(Path(s["bag"]).resolve()) for s in manifest.get("sequences", [])]
    where = os.path.commonpath(bags) if bags else str(folder)
    if len(bags) == 1:
        where = str(Path(where).parent)
    profile = {
        "bags": bags,
        "pairs": {k: v.get("pairs") for k, v in manifest.get("splits", {}).items()},
        "dataset": str(folder),
    }
    return Dataset(
        name=folder.name,
        digest=manifest_sha256[:DIGEST_CHARS],
        source_type="local",  # MLflow's LocalArtifactDatasetSource: a file:// URI
        source=json.dumps({"uri": Path(where).as_uri()}),
        profile=json.dumps(profile),
    )


def mark_experiment_kind(client: Any, experiment_id: str) -> None:
    """Tag the experiment as classic model development unless a user chose another kind."""
    experiment = client.get_experiment(experiment_id)
    if EXPERIMENT_KIND_TAG not in experiment.tags:
        client.set_experiment_tag(experiment_id, EXPERIMENT_KIND_TAG, EXPERIMENT_KIND)


def comparison_url(server: str, experiment_id: str, *, charts: bool = False) -> str:
    """The UI link that opens an experiment on its runs table (or, `charts`, its chart view).

    MLflow 3.18's UI picks its pages from a `workflowType` (URL, else the browser's last
    choice, else GenAI) rather than from the experiment's kind tag, so the link names it.
    """
    query = "workflowType=machine_learning" + ("&compareRunsMode=CHART" if charts else "")
    return f"{server.rstrip('/')}/#/experiments/{experiment_id}/runs?{query}"


def artifact_location(uri: str) -> str | None:
    """Artifacts of a local sqlite store go to `mlruns/` beside the database file (MLflow's
    default would be relative to whatever folder the command runs in); a server decides."""
    db = uri[len(_SQLITE) :] if uri.startswith(_SQLITE) else ""
    if db.startswith("/"):
        return (Path(db).parent / "mlruns").as_uri()
    return None


def pipeline_stage() -> str | None:
    """The DVC stage this command runs as (`DVC_STAGE`), or None when run by hand."""
    return os.environ.get(PIPELINE_ENV) or None


def run_experiment(cfg: TrackingParams, stage: str) -> str:
    """The experiment a new run of `stage` opens in: the pipeline's, or for a drive,
    benchmark or export run by hand, `cfg.adhoc_experiment`."""
    if stage in ADHOC_STAGES and pipeline_stage() is None:
        return cfg.adhoc_experiment
    return cfg.experiment


def _experiment_id(client: Any, name: str, location: str | None) -> str:
    experiment = client.get_experiment_by_name(name)
    if experiment is not None:
        if experiment.lifecycle_stage == "deleted":
            client.restore_experiment(experiment.experiment_id)
        return experiment.experiment_id
    try:
        return client.create_experiment(name, artifact_location=location)
    except Exception:  # created concurrently by another process
        experiment = client.get_experiment_by_name(name)
        if experiment is None:
            raise
        return experiment.experiment_id


@contextlib.contextmanager
def open_run(
    params: Params,
    variant: str,
    *,
    stage: str,
    run_id: str | None = None,
    root: str | Path = ".",
    name: str | None = None,
) -> Iterator[TrackedRun | None]:
    """Open (or, given `run_id`, re-open) the run of `variant` (named `name`, default the
    variant); None when tracking is disabled.

    The run ends FINISHED on success, FAILED on an error and KILLED on an interrupt.
    """
    cfg = params.tracking
    if not cfg.enabled:
        yield None
        return
    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    uri = tracking_uri(cfg, root)
    client = MlflowClient(tracking_uri=uri)
    run = None
    if run_id:
        try:
            run = client.get_run(run_id)
            if run.info.lifecycle_stage == "deleted":
                run = None
        except MlflowException:
            run = None
    experiment = cfg.experiment
    if run is None:
        experiment = run_experiment(cfg, stage)
        experiment_id = _experiment_id(client, experiment, artifact_location(uri))
        mark_experiment_kind(client, experiment_id)
        dvc_stage = pipeline_stage()
        run = client.create_run(
            experiment_id,
            run_name=name or variant,
            tags={
                "steerfuse.variant": variant,
                "steerfuse.run": name or variant,
                # runs of one row over train.seeds share steerfuse.variant: group by it in the UI
                "steerfuse.seed": str(params.train.seed),
                "steerfuse.pipeline": cfg.experiment,
                "steerfuse.adhoc": str(dvc_stage is None and stage in ADHOC_STAGES).lower(),
                **({"steerfuse.dvc_stage": dvc_stage} if dvc_stage else {}),
                **source_tags(root, stage),
            },
        )
    else:
        mark_experiment_kind(client, run.info.experiment_id)
        client.update_run(run.info.run_id, status="RUNNING")
        experiment = client.get_experiment(run.info.experiment_id).name
    tracked = TrackedRun(client, run.info.run_id, experiment, uri)
    tracked.set_tags({f"steerfuse.stage.{stage}": time.strftime("%Y-%m-%dT%H:%M:%S")})
    status = "FINISHED"
    try:
        yield tracked
    except (KeyboardInterrupt, SystemExit):  # Lightning turns Ctrl-C into sys.exit(1)
        status = "KILLED"
        raise
    except BaseException:
        status = "FAILED"
        raise
    finally:
        client.set_terminated(tracked.run_id, status=status)


def epoch_logger(run: TrackedRun):
    """A Lightning callback that logs each epoch's train/val losses, metrics and lr (step = epoch)."""
    from lightning.pytorch.callbacks import Callback
    from lightning.pytorch.utilities import rank_zero_only

    class EpochMetricsToMlflow(Callback):
        @rank_zero_only
        def on_train_epoch_end(self, trainer, pl_module) -> None:
            values = {
                k: float(v)
                for k, v in trainer.callback_metrics.items()
                if k.startswith(("train/", "val/")) and v.numel() == 1
            }
            if trainer.optimizers:
                values["lr"] = float(trainer.optimizers[0].param_groups[0]["lr"])
            run.log_metrics(values, step=trainer.current_epoch)

    return EpochMetricsToMlflow()
