# closed-loop: the expert and every exported row of study.variants drive the simulated car
# over the drive set (params.yaml `drive:`); then the table and the plot. Paths are
# relative to the repository root (wdir).
stages:
  drive-expert:
    wdir: ../..
    cmd: steerfuse drive --expert --params pipelines/closed-loop/params.yaml
    deps:
      - src/steerfuse/closedloop
      - src/steerfuse/sim
    params:
      - drive
      - sim
    metrics:
      - ${paths.metrics}/drive/expert.json:
          cache: false
    plots:
      - ${paths.plots}/drive/expert/trajectory.png:
          cache: false
      - ${paths.plots}/drive/expert/steering.png:
          cache: false

  drive:
    foreach: ${study.variants}
    do:
      wdir: ../..
      cmd: >-
        steerfuse drive --model ${export.out_dir}/${item}.onnx
        --params pipelines/closed-loop/params.yaml
      deps:
        - ${export.out_dir}/${item}.onnx
        - src/steerfuse/closedloop
        - src/steerfuse/sim
        - src/steerfuse/runtime
        - src/steerfuse/preprocess
      params:
        - drive
        - sim
        - node.watchdog_timeout_s
        - node.deadline_s
        - runtime.threads
      metrics:
        - ${paths.metrics}/drive/${item}.json:
            cache: false
      plots:
        - ${paths.plots}/drive/${item}/trajectory.png:
            cache: false
        - ${paths.plots}/drive/${item}/steering.png:
            cache: false

  report:
    wdir: ../..
    cmd: steerfuse report --params pipelines/closed-loop/params.yaml
    deps:
      - ${paths.metrics}/drive
      - src/steerfuse/closedloop/report.py
    params:
      - pipelines/closed-loop/params.yaml:
          - study
    outs:
      - ${paths.reports}/closed-loop.md:
          cache: false
      - ${paths.reports}/closed-loop.csv:
          cache: false
      - ${paths.reports}/closed-loop.png:
          cache: false
