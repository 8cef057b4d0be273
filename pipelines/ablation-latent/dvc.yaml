# ablation-latent: train and evaluate every run of the study (study.runs in params.yaml here) on the
# main pipeline's dataset, then the report. The same subcommands as the main pipeline, with
# this folder's parameter file; paths are relative to the repository root (wdir).
stages:
  # one run per study run and seed (train.seeds here): train@RUN-SEED -> models/RUN@sSEED
  train:
    matrix:
      run: ${study.runs}
      seed: ${train.seeds}
    wdir: ../..
    cmd: steerfuse train --run ${item.run} --seed ${item.seed} --params pipelines/ablation-latent/params.yaml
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
      - train
      - pipelines/ablation-latent/params.yaml:
          - model
          - train
          - study.runs.${item.run}
    outs:
      - ${paths.models}/${item.run}@s${item.seed}

  evaluate:
    matrix:
      run: ${study.runs}
      seed: ${train.seeds}
    wdir: ../..
    cmd: steerfuse evaluate --run ${item.run} --seed ${item.seed} --params pipelines/ablation-latent/params.yaml
    deps:
      - ${paths.dataset}
      - ${paths.models}/${item.run}@s${item.seed}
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
    params:
      - train.eval_batch_size
    metrics:
      - ${paths.metrics}/${item.run}@s${item.seed}.json:
          cache: false
    plots:
      - ${paths.plots}/${item.run}@s${item.seed}/test_predictions.png:
          cache: false

  report:
    wdir: ../..
    cmd: steerfuse report --params pipelines/ablation-latent/params.yaml
    deps:
      - ${paths.metrics}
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
      - pipelines/ablation-latent/params.yaml:
          - study
          - train.seeds
    outs:
      - ${paths.reports}/ablation-latent.md:
          cache: false
      - ${paths.reports}/ablation-latent.csv:
          cache: false
      - ${paths.reports}/ablation-latent.png:
          cache: false
