"""The MLflow UI in a real browser: the rows, their dataset, source and exported model.

The store is the shared workspace's (a real `steerfuse train` + `steerfuse export` of `ours`)
plus one more row trained here (`lidar`), copied so the workspace stays untouched. `mlflow
server` serves its UI on a free loopback port; Debian's headless Chromium, driven by
Playwright's Python package (no browser download), opens the comparison link the README
gives and reads the runs table.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
import yaml
from mlflow import MlflowClient

from servers import mlflow_server
from steerfuse import tracking
from steerfuse.cli import main

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WAIT_MS = 90_000


@pytest.fixture(scope="module")
def store(workspace, tmp_path_factory) -> tuple[Path, str]:
    """(sqlite file, experiment id): the workspace's store plus a `lidar` row (trained once)."""
    tmp_path = tmp_path_factory.mktemp("store")
    db = tmp_path / "mlflow.db"
    shutil.copyfile(workspace.root / "mlflow.db", db)
    params = yaml.safe_load(workspace.params_file.read_text())
    params["paths"] = {"dataset": str(workspace.dataset), "models": str(tmp_path / "models")}
    params["train"]["epochs"] = 1
    params["tracking"]["uri"] = f"sqlite:///{db}"
    pfile = tmp_path / "params.yaml"
    pfile.write_text(yaml.safe_dump(params))
    argv = ["train", "--variant", "lidar", "--params", str(pfile), "--root", str(tmp_path)]
    assert main(argv) == 0
    experiment = MlflowClient(f"sqlite:///{db}").get_experiment_by_name("exporttest")
    return db, experiment.experiment_id


@pytest.fixture
def ui(store, tmp_path: Path):
    db, experiment_id = store
    with mlflow_server(f"sqlite:///{db}", tmp_path / "server.log") as uri:
        yield uri, experiment_id, db


def test_the_store_records_kind_dataset_source_and_model(store, workspace) -> None:
    db, experiment_id = store
    client = MlflowClient(f"sqlite:///{db}")
    experiment = client.get_experiment(experiment_id)
    assert experiment.tags[tracking.EXPERIMENT_KIND_TAG] == "custom_model_development"
    runs = {r.info.run_name: r for r in client.search_runs([experiment_id])}
    assert set(runs) == {"ours", "lidar"}
    digest = hashlib.sha256((workspace.dataset / "manifest.json").read_bytes()).hexdigest()
    for run in runs.values():
        (inp,) = run.inputs.dataset_inputs
        assert inp.dataset.digest == digest[: tracking.DIGEST_CHARS]
        assert str(workspace.train_bag.parent.resolve()) in inp.dataset.source
        assert run.data.tags["mlflow.source.name"] == "steerfuse train"
        assert run.data.tags["mlflow.source.type"] == "LOCAL"
        assert len(run.data.tags["mlflow.source.git.commit"]) >= 7
    # the exported ONNX model is a logged model of the run that trained it
    models = client.search_logged_models(experiment_ids=[experiment_id])
    assert [m.source_run_id for m in models] == [runs["ours"].info.run_id]
    assert [o.model_id for o in runs["ours"].outputs.model_outputs] == [models[0].model_id]


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium installed (.ci/install-browser.sh)")
def test_runs_table_shows_the_rows_with_dataset_source_and_model(ui, workspace, tmp_path) -> None:
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright not installed")
    uri, experiment_id, _ = ui
    link = tracking.comparison_url(uri, experiment_id)
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch_persistent_context(
            str(tmp_path / "chromium"),
            executable_path=CHROMIUM,
            headless=True,
            args=FLAGS,
            viewport={"width": 2400, "height": 1200},
        )
        # a slow CI machine took over 30 s (Playwright's default) to load the UI's bundles
        # from the one-worker server; every wait, navigation included, gets this bound
        browser.set_default_timeout(WAIT_MS)
        try:
            page = browser.new_page()
            page.goto(link, wait_until="domcontentloaded")
            table = page.get_by_role("grid").first
            for name in ("ours", "lidar", "steerfuse train"):
                table.get_by_text(name, exact=True).first.wait_for()
            page.get_by_text("2 matching runs").wait_for()
            text = table.inner_text()
            page.screenshot(path=str(tmp_path / "runs.png"))
            url = page.url
            # the documented chart view: a chart per metric; the per-epoch ones by prefix,
            # the single figures (size.params, size.flops, test.*, bench.*) in "Model metrics"
            page.goto(
                tracking.comparison_url(uri, experiment_id, charts=True),
                wait_until="domcontentloaded",
            )
            page.get_by_text("val/rmse").first.wait_for()
            section = page.get_by_text("Model metrics").first
            section.wait_for()
            section.scroll_into_view_if_needed()  # its charts are drawn once in view
            page.mouse.move(1200, 600)
            page.mouse.wheel(0, 800)
            for metric in ("size.params", "size.flops"):
                page.get_by_text(metric, exact=True).first.wait_for()
        finally:
            browser.close()
    assert "/runs" in url  # the runs table, not the GenAI overview
    assert "Run Name" in text and "Dataset" in text and "Models" in text
    digest = hashlib.sha256((workspace.dataset / "manifest.json").read_bytes()).hexdigest()
    shown = f"dataset ({digest[: tracking.DIGEST_CHARS]})"
    assert text.count(shown) == 2  # both rows: the name (digest) of their dataset
    assert text.count("Training") >= 2  # ... with its context
    # ours' exported ONNX model in the Models column: its registered name and version
    assert "steerfuse-exporttest-ours" in text and "v1" in text
