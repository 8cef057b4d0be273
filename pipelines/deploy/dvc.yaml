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
        --duration ${item.duration_s} --track ${item.track} --force
        --params pipelines/deploy/params.yaml
      deps:
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags/__init__.py
        - src/steerfuse/bags/types.py
        - src/steerfuse/bags/writer.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/simulate.py
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/errors.py
        - src/steerfuse/preprocess/__init__.py
        - src/steerfuse/preprocess/geometry.py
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
        - src/steerfuse/bags/__init__.py
        - src/steerfuse/bags/event_packet.py
        - src/steerfuse/bags/events.py
        - src/steerfuse/bags/integrity.py
        - src/steerfuse/bags/reader.py
        - src/steerfuse/bags/ros1_linear.py
        - src/steerfuse/bags/storage_check.py
        - src/steerfuse/bags/types.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/extract.py
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/data/__init__.py
        - src/steerfuse/data/alloc.py
        - src/steerfuse/data/cleansing.py
        - src/steerfuse/data/dataset.py
        - src/steerfuse/data/extract.py
        - src/steerfuse/data/perturb.py
        - src/steerfuse/data/plan.py
        - src/steerfuse/data/source.py
        - src/steerfuse/data/splits.py
        - src/steerfuse/data/storage.py
        - src/steerfuse/data/targets.py
        - src/steerfuse/data/topics.py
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
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/data/__init__.py
        - src/steerfuse/data/dataset.py
        - src/steerfuse/data/perturb.py
        - src/steerfuse/data/splits.py
        - src/steerfuse/data/storage.py
        - src/steerfuse/errors.py
        - src/steerfuse/models
        - src/steerfuse/preprocess/__init__.py
        - src/steerfuse/preprocess/contract.py
        - src/steerfuse/preprocess/depth.py
        - src/steerfuse/preprocess/events.py
        - src/steerfuse/preprocess/geometry.py
        - src/steerfuse/preprocess/normalise.py
        - src/steerfuse/tracking/__init__.py
        - src/steerfuse/tracking/runs.py
        - src/steerfuse/training/__init__.py
        - src/steerfuse/training/augment.py
        - src/steerfuse/training/batchnorm.py
        - src/steerfuse/training/checkpoint.py
        - src/steerfuse/training/compute.py
        - src/steerfuse/training/data.py
        - src/steerfuse/training/fit.py
        - src/steerfuse/training/losses.py
        - src/steerfuse/training/metrics.py
        - src/steerfuse/training/module.py
        - src/steerfuse/training/progress.py
        - src/steerfuse/training/state.py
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
        - src/steerfuse/bags/__init__.py
        - src/steerfuse/bags/event_packet.py
        - src/steerfuse/bags/events.py
        - src/steerfuse/bags/integrity.py
        - src/steerfuse/bags/reader.py
        - src/steerfuse/bags/ros1_linear.py
        - src/steerfuse/bags/storage_check.py
        - src/steerfuse/bags/types.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/export.py
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/data/__init__.py
        - src/steerfuse/data/cleansing.py
        - src/steerfuse/data/dataset.py
        - src/steerfuse/data/perturb.py
        - src/steerfuse/data/plan.py
        - src/steerfuse/data/source.py
        - src/steerfuse/data/splits.py
        - src/steerfuse/data/storage.py
        - src/steerfuse/data/targets.py
        - src/steerfuse/data/topics.py
        - src/steerfuse/errors.py
        - src/steerfuse/export/__init__.py
        - src/steerfuse/export/branch_merge.py
        - src/steerfuse/export/centre_taps.py
        - src/steerfuse/export/metadata.py
        - src/steerfuse/export/onnx_file.py
        - src/steerfuse/export/parity.py
        - src/steerfuse/export/quantize.py
        - src/steerfuse/export/variant.py
        - src/steerfuse/models
        - src/steerfuse/plotting.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/runtime/__init__.py
        - src/steerfuse/runtime/accuracy.py
        - src/steerfuse/runtime/branches.py
        - src/steerfuse/runtime/metadata.py
        - src/steerfuse/runtime/movie.py
        - src/steerfuse/runtime/replay.py
        - src/steerfuse/runtime/runner.py
        - src/steerfuse/runtime/session.py
        - src/steerfuse/runtime/stream.py
        - src/steerfuse/tracking/__init__.py
        - src/steerfuse/tracking/models.py
        - src/steerfuse/tracking/runs.py
        - src/steerfuse/training/__init__.py
        - src/steerfuse/training/augment.py
        - src/steerfuse/training/batchnorm.py
        - src/steerfuse/training/checkpoint.py
        - src/steerfuse/training/clip.py
        - src/steerfuse/training/compute.py
        - src/steerfuse/training/data.py
        - src/steerfuse/training/evaluate.py
        - src/steerfuse/training/losses.py
        - src/steerfuse/training/metrics.py
        - src/steerfuse/training/module.py
        - src/steerfuse/training/plots.py
        - src/steerfuse/training/progress.py
        - src/steerfuse/training/state.py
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
        - src/steerfuse/bags/__init__.py
        - src/steerfuse/bags/event_packet.py
        - src/steerfuse/bags/events.py
        - src/steerfuse/bags/integrity.py
        - src/steerfuse/bags/reader.py
        - src/steerfuse/bags/ros1_linear.py
        - src/steerfuse/bags/storage_check.py
        - src/steerfuse/bags/types.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/evaluate.py
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/data/__init__.py
        - src/steerfuse/data/cleansing.py
        - src/steerfuse/data/dataset.py
        - src/steerfuse/data/perturb.py
        - src/steerfuse/data/plan.py
        - src/steerfuse/data/source.py
        - src/steerfuse/data/splits.py
        - src/steerfuse/data/storage.py
        - src/steerfuse/data/targets.py
        - src/steerfuse/data/topics.py
        - src/steerfuse/errors.py
        - src/steerfuse/models
        - src/steerfuse/plotting.py
        - src/steerfuse/preprocess
        - src/steerfuse/progress.py
        - src/steerfuse/runtime/__init__.py
        - src/steerfuse/runtime/accuracy.py
        - src/steerfuse/runtime/branches.py
        - src/steerfuse/runtime/metadata.py
        - src/steerfuse/runtime/movie.py
        - src/steerfuse/runtime/replay.py
        - src/steerfuse/runtime/runner.py
        - src/steerfuse/runtime/session.py
        - src/steerfuse/runtime/stream.py
        - src/steerfuse/tracking/__init__.py
        - src/steerfuse/tracking/runs.py
        - src/steerfuse/training/__init__.py
        - src/steerfuse/training/augment.py
        - src/steerfuse/training/batchnorm.py
        - src/steerfuse/training/checkpoint.py
        - src/steerfuse/training/clip.py
        - src/steerfuse/training/compute.py
        - src/steerfuse/training/data.py
        - src/steerfuse/training/evaluate.py
        - src/steerfuse/training/losses.py
        - src/steerfuse/training/metrics.py
        - src/steerfuse/training/module.py
        - src/steerfuse/training/plots.py
        - src/steerfuse/training/progress.py
        - src/steerfuse/training/state.py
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
        - src/steerfuse/config/__init__.py
        - src/steerfuse/config/common.py
        - src/steerfuse/config/drive.py
        - src/steerfuse/config/extract.py
        - src/steerfuse/config/loader.py
        - src/steerfuse/config/model.py
        - src/steerfuse/config/movie.py
        - src/steerfuse/config/node.py
        - src/steerfuse/config/overlay.py
        - src/steerfuse/config/report.py
        - src/steerfuse/config/robustness.py
        - src/steerfuse/config/runtime.py
        - src/steerfuse/config/sim.py
        - src/steerfuse/config/study.py
        - src/steerfuse/config/train.py
        - src/steerfuse/errors.py
        - src/steerfuse/export/__init__.py
        - src/steerfuse/export/torch_bench.py
        - src/steerfuse/models
        - src/steerfuse/preprocess/__init__.py
        - src/steerfuse/preprocess/contract.py
        - src/steerfuse/preprocess/depth.py
        - src/steerfuse/preprocess/events.py
        - src/steerfuse/preprocess/normalise.py
        - src/steerfuse/progress.py
        - src/steerfuse/runtime/__init__.py
        - src/steerfuse/runtime/bench.py
        - src/steerfuse/runtime/branches.py
        - src/steerfuse/runtime/metadata.py
        - src/steerfuse/runtime/overlap.py
        - src/steerfuse/runtime/runner.py
        - src/steerfuse/runtime/session.py
        - src/steerfuse/tracking/__init__.py
        - src/steerfuse/tracking/bench.py
        - src/steerfuse/tracking/runs.py
        - src/steerfuse/training/__init__.py
        - src/steerfuse/training/augment.py
        - src/steerfuse/training/batchnorm.py
        - src/steerfuse/training/checkpoint.py
        - src/steerfuse/training/losses.py
        - src/steerfuse/training/metrics.py
        - src/steerfuse/training/module.py
        - src/steerfuse/training/state.py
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
      - src/steerfuse/bags/__init__.py
      - src/steerfuse/bags/event_packet.py
      - src/steerfuse/bags/events.py
      - src/steerfuse/bags/integrity.py
      - src/steerfuse/bags/reader.py
      - src/steerfuse/bags/ros1_linear.py
      - src/steerfuse/bags/storage_check.py
      - src/steerfuse/bags/types.py
      - src/steerfuse/closedloop
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/report.py
      - src/steerfuse/config/__init__.py
      - src/steerfuse/config/common.py
      - src/steerfuse/config/drive.py
      - src/steerfuse/config/extract.py
      - src/steerfuse/config/loader.py
      - src/steerfuse/config/model.py
      - src/steerfuse/config/movie.py
      - src/steerfuse/config/node.py
      - src/steerfuse/config/overlay.py
      - src/steerfuse/config/report.py
      - src/steerfuse/config/robustness.py
      - src/steerfuse/config/runtime.py
      - src/steerfuse/config/sim.py
      - src/steerfuse/config/study.py
      - src/steerfuse/config/train.py
      - src/steerfuse/data/__init__.py
      - src/steerfuse/data/cleansing.py
      - src/steerfuse/data/dataset.py
      - src/steerfuse/data/perturb.py
      - src/steerfuse/data/plan.py
      - src/steerfuse/data/source.py
      - src/steerfuse/data/splits.py
      - src/steerfuse/data/storage.py
      - src/steerfuse/data/targets.py
      - src/steerfuse/data/topics.py
      - src/steerfuse/errors.py
      - src/steerfuse/plotting.py
      - src/steerfuse/preprocess
      - src/steerfuse/reports
      - src/steerfuse/runtime/__init__.py
      - src/steerfuse/runtime/accuracy.py
      - src/steerfuse/runtime/branches.py
      - src/steerfuse/runtime/metadata.py
      - src/steerfuse/runtime/replay.py
      - src/steerfuse/runtime/runner.py
      - src/steerfuse/runtime/session.py
      - src/steerfuse/runtime/stream.py
      - src/steerfuse/sim/__init__.py
      - src/steerfuse/sim/camera.py
      - src/steerfuse/sim/controller.py
      - src/steerfuse/sim/events.py
      - src/steerfuse/sim/lidar.py
      - src/steerfuse/sim/raycast.py
      - src/steerfuse/sim/rig.py
      - src/steerfuse/sim/simulator.py
      - src/steerfuse/sim/textures.py
      - src/steerfuse/sim/track.py
      - src/steerfuse/sim/vehicle.py
      - src/steerfuse/tracking/__init__.py
      - src/steerfuse/tracking/runs.py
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
