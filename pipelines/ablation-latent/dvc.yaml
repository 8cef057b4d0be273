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
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/models
      - src/steerfuse/preprocess
      - src/steerfuse/tracking
      - src/steerfuse/training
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
      - ${paths.plots}    # test_predictions.csv per run and seed: the paired bootstrap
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
      - pipelines/ablation-latent/params.yaml:
          - study
          - train.seeds
      - params.yaml:  # the bootstrap's resamples, seed and confidence
          - report
    outs:
      - ${paths.reports}/ablation-latent.md:
          cache: false
      - ${paths.reports}/ablation-latent.csv:
          cache: false
      - ${paths.reports}/ablation-latent.png:
          cache: false
