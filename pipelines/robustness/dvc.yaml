# robustness: every fused row of Table I, trained by the main pipeline, under the
# `robustness:` grid of the main params.yaml; then the table and the plot. Paths are
# relative to the repository root (wdir).
stages:
  robustness:
    foreach: ${study.variants}
    do:
      wdir: ../..
      # the first seed's run of the row (as the main pipeline exports it)
      cmd: >-
        steerfuse robustness --variant ${item} --seed ${train.seeds[0]}
        --params pipelines/robustness/params.yaml
      deps:
        - ${paths.dataset}
        - ${paths.models}/${item}@s${train.seeds[0]}
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/robustness.py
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
        - robustness
        - train.eval_batch_size
      metrics:
        - ${paths.metrics}/robustness/${item}.json:
            cache: false

  report:
    wdir: ../..
    cmd: steerfuse report --params pipelines/robustness/params.yaml
    deps:
      - ${paths.metrics}/robustness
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
      - pipelines/robustness/params.yaml:
          - study
    outs:
      - ${paths.reports}/robustness.md:
          cache: false
      - ${paths.reports}/robustness.csv:
          cache: false
      - ${paths.reports}/robustness.png:
          cache: false
