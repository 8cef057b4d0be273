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
        - src/steerfuse/sim
        - src/steerfuse/bags/writer.py
        - src/steerfuse/bags/types.py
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
      - src/steerfuse/bags
      - src/steerfuse/preprocess
      - src/steerfuse/data
    params:
      - extract
      - topics
      - calibration
      - sequences
      - paths.bags
      - paths.dataset
    outs:
      - ${paths.dataset}
