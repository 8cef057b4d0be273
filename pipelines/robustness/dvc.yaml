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
        - src/steerfuse/data/perturb.py
        - src/steerfuse/preprocess
        - src/steerfuse/training/robustness.py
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
      - src/steerfuse/report_studies.py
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
