# The main pipeline: simulated (or real) bags -> dataset -> every Table I row -> report.
# Every stage is one `steerfuse` subcommand; all tunables come from params.yaml.
stages:
  simulate:
    foreach: ${sequences}
    do:
      cmd: >-
        steerfuse simulate --out ${paths.bags}/${item.name}.bag --seed ${item.seed}
        --duration ${item.duration_s} --track ${item.track} --sequence ${item.name} --force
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
        - sequences  # an entry's `dart` (its seed, duration and track are in the cmd)
      outs:
        - ${paths.bags}/${item.name}.bag

  extract:
    cmd: steerfuse extract
    deps:
      - ${paths.bags}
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
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/models
      - src/steerfuse/preprocess
      - src/steerfuse/tracking
      - src/steerfuse/training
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
