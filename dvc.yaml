# The main pipeline: simulated (or real) bags -> dataset -> every Table I row -> report.
# Every stage is one `steerfuse` subcommand; all tunables come from params.yaml.
stages:
  simulate:
    foreach: ${sequences}
    do:
      cmd: >-
        steerfuse simulate --out ${paths.bags}/${item.name}.bag --seed ${item.seed}
        --duration ${item.duration_s} --track ${item.track} --force
      params:
        - sim
        - calibration
        - topics
      outs:
        - ${paths.bags}/${item.name}.bag
