# closed-loop: the expert and every exported row of study.variants drive the simulated car
# drive.laps laps on each track of the drive set (params.yaml `drive:`), each lap from a
# seeded random start; then the table (completion with its Wilson interval, lap time against
# the expert, collisions per km) and the plots. Paths are
# relative to the repository root (wdir).
stages:
  drive-expert:
    wdir: ../..
    cmd: steerfuse drive --expert --params pipelines/closed-loop/params.yaml
    deps:
      # source: python -m steerfuse.devtools.dvc_deps --write
      - src/steerfuse/__init__.py
      - src/steerfuse/atomic.py
      - src/steerfuse/bags
      - src/steerfuse/closedloop
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/drive.py
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/plotting.py
      - src/steerfuse/preprocess
      - src/steerfuse/runtime
      - src/steerfuse/sim
      - src/steerfuse/tracking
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
        # source: python -m steerfuse.devtools.dvc_deps --write
        - src/steerfuse/__init__.py
        - src/steerfuse/atomic.py
        - src/steerfuse/bags
        - src/steerfuse/closedloop
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/drive.py
        - src/steerfuse/config
        - src/steerfuse/data
        - src/steerfuse/errors.py
        - src/steerfuse/plotting.py
        - src/steerfuse/preprocess
        - src/steerfuse/runtime
        - src/steerfuse/sim
        - src/steerfuse/tracking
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
      - drive
      - sim.world
      - pipelines/closed-loop/params.yaml:
          - study
    outs:
      - ${paths.reports}/closed-loop.md:
          cache: false
      - ${paths.reports}/closed-loop.csv:
          cache: false
      - ${paths.reports}/closed-loop.png:
          cache: false
      - ${paths.reports}/closed-loop-tracks.png:
          cache: false
