# ablation-components: train and evaluate every run of the study (study.runs in params.yaml here) on the
# main pipeline's dataset, then the report. The same subcommands as the main pipeline, with
# this folder's parameter file; paths are relative to the repository root (wdir).
stages:
  # one run per study run and seed (train.seeds here): train@RUN-SEED -> models/RUN@sSEED
  train:
    matrix:
      run: ${study.runs}
      seed: ${train.seeds}
    wdir: ../..
    cmd: steerfuse train --run ${item.run} --seed ${item.seed} --params pipelines/ablation-components/params.yaml
    deps:
      - ${paths.dataset}
      - src/steerfuse/models
      - src/steerfuse/preprocess/normalise.py
      - src/steerfuse/training/augment.py
      - src/steerfuse/training/batchnorm.py
      - src/steerfuse/training/data.py
      - src/steerfuse/training/fit.py
      - src/steerfuse/training/losses.py
      - src/steerfuse/training/module.py
      - src/steerfuse/training/state.py
    params:
      - model
      - train
      - pipelines/ablation-components/params.yaml:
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
    cmd: steerfuse evaluate --run ${item.run} --seed ${item.seed} --params pipelines/ablation-components/params.yaml
    deps:
      - ${paths.dataset}
      - ${paths.models}/${item.run}@s${item.seed}
      - src/steerfuse/training/evaluate.py
      - src/steerfuse/training/metrics.py
      - src/steerfuse/training/plots.py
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
    cmd: steerfuse report --params pipelines/ablation-components/params.yaml
    deps:
      - ${paths.metrics}
      - src/steerfuse/report_studies.py
    params:
      - pipelines/ablation-components/params.yaml:
          - study
          - train.seeds
    outs:
      - ${paths.reports}/ablation-components.md:
          cache: false
      - ${paths.reports}/ablation-components.csv:
          cache: false
      - ${paths.reports}/ablation-components.png:
          cache: false
