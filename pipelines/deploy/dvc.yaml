# deploy: the resolution study (issue 17). `ours` trained, exported, evaluated and
# benchmarked end to end at each resolution of study.resolutions (name -> its parameter
# file: extract.downscale and its own folders), then reports/deploy.{md,csv,png}: test RMSE
# and EVA against end-to-end FPS, the target drawn. The same subcommands as the main
# pipeline; paths are relative to the repository root (wdir).
#
#   dvc repro pipelines/deploy/dvc.yaml
stages:
  simulate:
    foreach: ${sequences}
    do:
      wdir: ../..
      cmd: >-
        steerfuse simulate --out ${paths.bags}/${item.name}.bag --seed ${item.seed}
        --duration ${item.duration_s} --track ${item.track} --sequence ${item.name} --force
        --params pipelines/deploy/params.yaml
      deps:
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/simulate.py
        - src/steerfuse/config
        - src/steerfuse/errors.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/sim
      params:
        - sim
        - calibration
        - topics
      outs:
        - ${paths.bags}/${item.name}.bag

  extract:
    foreach: ${study.resolutions}
    do:
      wdir: ../..
      cmd: steerfuse extract --params ${item} --force
      deps:
        - ${paths.bags}
        - ${item}
        - pipelines/deploy/params.yaml
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/extract.py
        - src/steerfuse/config
        - src/steerfuse/data
        - src/steerfuse/errors.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
      params:
        - extract
        - topics
        - calibration
      outs:
        - pipelines/deploy/${key}/dataset

  train:
    foreach: ${study.resolutions}
    do:
      wdir: ../..
      cmd: steerfuse train --variant ${study.variants[0]} --params ${item}
      deps:
        - pipelines/deploy/${key}/dataset
        - ${item}
        - pipelines/deploy/params.yaml
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/train.py
        - src/steerfuse/config
        - src/steerfuse/data
        - src/steerfuse/errors.py
        - src/steerfuse/models
        - src/steerfuse/preprocess
        - src/steerfuse/tracking
        - src/steerfuse/training
      params:
        - model
        - pipelines/deploy/params.yaml:
            - train
      outs:
        - pipelines/deploy/${key}/models/${study.variants[0]}

  export:
    foreach: ${study.resolutions}
    do:
      wdir: ../..
      cmd: steerfuse export --variant ${study.variants[0]} --params ${item} --force
      deps:
        - pipelines/deploy/${key}/models/${study.variants[0]}
        - pipelines/deploy/${key}/dataset
        - ${item}
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/export.py
        - src/steerfuse/config
        - src/steerfuse/data
        - src/steerfuse/errors.py
        - src/steerfuse/export
        - src/steerfuse/models
        - src/steerfuse/plotting.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/runtime
        - src/steerfuse/tracking
        - src/steerfuse/training
      params:
        - export
        - pipelines/deploy/params.yaml:
            - export
      outs:
        - pipelines/deploy/${key}/exports

  evaluate:
    foreach: ${study.resolutions}
    do:
      wdir: ../..
      cmd: steerfuse evaluate --variant ${study.variants[0]} --params ${item}
      deps:
        - pipelines/deploy/${key}/dataset
        - pipelines/deploy/${key}/models/${study.variants[0]}
        - pipelines/deploy/${key}/exports
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/evaluate.py
        - src/steerfuse/config
        - src/steerfuse/data
        - src/steerfuse/errors.py
        - src/steerfuse/models
        - src/steerfuse/plotting.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/runtime
        - src/steerfuse/tracking
        - src/steerfuse/training
      metrics:
        - pipelines/deploy/${key}/metrics/${study.variants[0]}.json:
            cache: false

  bench:
    foreach: ${study.resolutions}
    do:
      wdir: ../..
      cmd: >-
        steerfuse bench runtime --model pipelines/deploy/${key}/exports/${study.variants[0]}.onnx
        --params ${item} --no-torch --no-mlflow
        --out pipelines/deploy/${key}/metrics/bench/${study.variants[0]}.json
      deps:
        - pipelines/deploy/${key}/exports
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/bench_runtime.py
        - src/steerfuse/config
        - src/steerfuse/errors.py
        - src/steerfuse/export
        - src/steerfuse/models
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/runtime
        - src/steerfuse/tracking
        - src/steerfuse/training
      params:
        - runtime
      metrics:
        - pipelines/deploy/${key}/metrics/bench/${study.variants[0]}.json:
            cache: false

  report:
    wdir: ../..
    cmd: steerfuse report --params pipelines/deploy/params.yaml
    deps:
      - pipelines/deploy/ds4/metrics
      - pipelines/deploy/ds2/metrics
      - pipelines/deploy/ds1/metrics
      # source: python -m steerfuse.devtools.dvc_deps --write
      - src/steerfuse/__init__.py
      - src/steerfuse/atomic.py
      - src/steerfuse/bags
      - src/steerfuse/closedloop
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/report.py
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/plotting.py
      - src/steerfuse/preprocess
      - src/steerfuse/reports
      - src/steerfuse/runtime
      - src/steerfuse/sim
      - src/steerfuse/tracking
    params:
      - runtime.target_fps
      - pipelines/deploy/params.yaml:
          - study
    outs:
      - ${paths.reports}/deploy.md:
          cache: false
      - ${paths.reports}/deploy.csv:
          cache: false
      - ${paths.reports}/deploy.png:
          cache: false
