"""The MLflow UI's runs table of `table1` after a few pipeline runs and ten quick drives.

Not a test: `python tests/tracking/screenshot_table1.py OUT.png` builds a scratch sqlite store
in a temporary folder with the project's own tracking calls (six pipeline-like training runs,
three rows x two seeds, as `dvc repro` runs them with DVC_STAGE set; then ten drives typed by
hand), serves it with `mlflow server`, and saves a screenshot of the table1 runs table taken
with Debian's headless Chromium through Playwright (.ci/install-browser.sh). Prints how many
runs each experiment holds.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import yaml
from mlflow import MlflowClient

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from servers import mlflow_server  # noqa: E402
from steerfuse import tracking  # noqa: E402
from steerfuse.config import load_params  # noqa: E402

ROWS = ("lidar", "event", "ours")
SEEDS = (0, 1)
QUICK_DRIVES = 10
FLAGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]


def scenario(root: Path) -> dict[str, int]:
    pfile = root / "params.yaml"
    pfile.write_text(yaml.safe_dump({"tracking": {"experiment": "table1"}}))
    params = load_params(pfile, missing_ok=True)
    dataset = root / "data" / "dataset"
    dataset.mkdir(parents=True)
    bag = root / "data" / "bags" / "seq0.bag"
    bag.parent.mkdir(parents=True)
    bag.write_bytes(b"")
    manifest = {"sequences": [{"bag": str(bag)}], "splits": {"train": {"pairs": 320}}}
    (dataset / "manifest.json").write_text(json.dumps(manifest))
    digest = "0123456789abcdef" * 4
    for i, row in enumerate(ROWS):
        for seed in SEEDS:
            os.environ[tracking.PIPELINE_ENV] = f"train@{row}-{seed}"
            p = dataclasses.replace(params, train=dataclasses.replace(params.train, seed=seed))
            name = f"{row}@s{seed}"
            with tracking.open_run(p, row, stage="train", root=root, name=name) as run:
                run.log_dataset(dataset, digest, "training")
                run.log_metrics({"test.rmse": 3.0 + i + 0.1 * seed})
    os.environ.pop(tracking.PIPELINE_ENV)
    for k in range(QUICK_DRIVES):  # `steerfuse drive --model exports/lidar.onnx`, by hand
        with tracking.open_run(params, "lidar", stage="drive", root=root, name="lidar") as run:
            run.log_metrics({"completion_rate": float(k % 2), "progress_mean": 0.5 + k / 50})
    client = MlflowClient(tracking_uri=tracking.tracking_uri(params.tracking, root))
    return {e.name: len(client.search_runs([e.experiment_id])) for e in client.search_experiments()}


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no chromium: run .ci/install-browser.sh")
    with tempfile.TemporaryDirectory(prefix="table1-") as tmp:
        root = Path(tmp)
        counts = scenario(root)
        print(json.dumps(counts))
        uri = f"sqlite:///{root / 'mlflow.db'}"
        experiment = MlflowClient(tracking_uri=uri).get_experiment_by_name("table1")
        with mlflow_server(uri, root / "server.log") as server, sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                str(root / "chromium"),
                executable_path=chromium,
                headless=True,
                args=FLAGS,
                viewport={"width": 1600, "height": 700},
            )
            browser.set_default_timeout(120_000)
            try:
                page = browser.new_page()
                link = tracking.comparison_url(server, experiment.experiment_id)
                page.goto(link, wait_until="domcontentloaded")
                table = page.get_by_role("grid").first
                table.get_by_text("ours@s1", exact=True).first.wait_for()
                page.get_by_text(f"{len(ROWS) * len(SEEDS)} matching runs").wait_for()
                page.wait_for_timeout(1500)  # let the dataset column settle
                page.screenshot(path=str(out))
                print(table.inner_text())
            finally:
                browser.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]))
