# The main pipeline: simulated (or real) bags -> dataset -> every Table I row -> report.
# Every stage is one `steerfuse` subcommand; all tunables come from params.yaml.
stages:
  simulate:
    foreach: ${sequences}
    do:
      cmd: >-
        steerfuse simulate --out ${paths.bags}/${item.name}.bag --seed ${item.seed}
        --duration ${item.duration_s} --track ${item.track} --force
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
    cmd: steerfuse extract
    deps:
      - ${paths.bags}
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
      - sequences
      - paths.bags
      - paths.dataset
    outs:
      - ${paths.dataset}

  # one run per row and seed (train.seeds): stage train@ROW-SEED writes models/ROW@sSEED
  train:
    matrix:
      variant: ${train.variants}
      seed: ${train.seeds}
    cmd: steerfuse train --variant ${item.variant} --seed ${item.seed}
    deps:
      - ${paths.dataset}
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
      - train.epochs
      - train.batch_size
      - train.eval_batch_size
      - train.gradient_clip_val
      - train.rows
      - train.kl_weight
      - train.flip_p
      - train.max_train_pairs
      - train.bn_recalibration_pairs
      - train.bn_momentum
      - train.optimiser
      - train.normalisation
      - train.deterministic
    outs:
      # model.ckpt (best epoch on the validation split), normalisation.json, train.json.
      # Work in progress lives in models/.resume/NAME (not an output, so an interrupted
      # `dvc repro` resumes it instead of DVC deleting it).
      - ${paths.models}/${item.variant}@s${item.seed}

  evaluate:
    matrix:
      variant: ${train.variants}
      seed: ${train.seeds}
    cmd: steerfuse evaluate --variant ${item.variant} --seed ${item.seed}
    deps:
      - ${paths.dataset}
      - ${paths.models}/${item.variant}@s${item.seed}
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
      # the first seed's run also writes plots/NAME/test_clip.mp4 (logged to MLflow): the
      # exported model (exports/ROW.onnx, the first seed's) on the first test bag
      - ${export.out_dir}/${item.variant}.onnx
    params:
      - train.eval_batch_size
      - train.seeds
      - movie
    metrics:
      - ${paths.metrics}/${item.variant}@s${item.seed}.json:
          cache: false
    plots:
      - ${paths.plots}/${item.variant}@s${item.seed}/test_predictions.csv:
          cache: false
          template: scatter
          x: truth_deg
          y: prediction_deg
          x_label: ground truth [deg]
          y_label: prediction [deg]
          title: ${item.variant} seed ${item.seed} - predicted against true steering, test bags
      - ${paths.plots}/${item.variant}@s${item.seed}/test_predictions.png:
          cache: false

  export:
    foreach: ${train.variants}
    do:
      # the car gets the first seed's run
      cmd: steerfuse export --variant ${item} --seed ${train.seeds[0]} --force
      deps:
        - ${paths.models}/${item}@s${train.seeds[0]}
        - ${paths.dataset}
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
        - tracking
      outs:
        - ${export.out_dir}/${item}.onnx
      metrics:
        - ${export.out_dir}/${item}.json:
            cache: false

  benchmark:
    foreach: ${train.variants}
    do:
      cmd: >-
        steerfuse bench runtime --model ${export.out_dir}/${item}.onnx
        --out ${paths.metrics}/bench/${item}.json
      deps:
        - ${export.out_dir}/${item}.onnx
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
        - ${paths.metrics}/bench/${item}.json:
            cache: false

  report:
    cmd: steerfuse report
    deps:
      # every metrics/NAME.json (and metrics/bench/NAME.json once the runtime benchmark
      # stage writes them there: the CPU FPS column)
      - ${paths.metrics}
      # test predictions of every (row, seed): the paired bootstrap
      - ${paths.plots}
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
      - train.variants
      - train.seeds
      - train.rows
      - train.gradient_clip_val
      - train.optimiser.lr
      - train.optimiser.weight_decay
      - report
    outs:
      - ${paths.reports}/table1.md:
          cache: false
      - ${paths.reports}/table1.csv:
          cache: false
      - ${paths.reports}/table1.png:
          cache: false

plots:
  - Test steering over time (ground truth and prediction per row, seed 0):
      template: linear
      x: pair
      x_label: test pair (bags in order)
      y_label: steering [deg]
      y:
        plots/event@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/lidar@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/output@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/ramnet@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/fpn@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/efnet@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/drfuser@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/cmx@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/renet@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/safusion@s0/test_predictions.csv: [truth_deg, prediction_deg]
        plots/ours@s0/test_predictions.csv: [truth_deg, prediction_deg]
