#!/usr/bin/env bash
# Debian's headless-capable Chromium for the MLflow UI browser test
# (tests/training/test_mlflow_browser.py). Idempotent: does nothing when it is installed.
set -euo pipefail
if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium >/dev/null
