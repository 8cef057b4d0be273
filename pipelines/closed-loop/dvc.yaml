# closed-loop: the expert and every exported row of study.variants drive the simulated car
# over the drive set (params.yaml `drive:`); then the table and the plot. Paths are
# relative to the repository root (wdir).
stages:
  drive-expert:
    wdir: ../..
    cmd: steerfuse drive --expert --params pipelines/closed-loop/params.yaml
    deps:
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
      - src/steerfuse/closedloop/__init__.py
      - src/steerfuse/closedloop/drivers.py
      - src/steerfuse/closedloop/geometry.py
      - src/steerfuse/closedloop/loop.py
      - src/steerfuse/closedloop/metrics.py
      - src/steerfuse/closedloop/plots.py
      - src/steerfuse/closedloop/row.py
      - src/steerfuse/closedloop/sensors.py
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/drive.py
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
        - src/steerfuse/bags/__init__.py
        - src/steerfuse/bags/event_packet.py
        - src/steerfuse/bags/events.py
        - src/steerfuse/bags/integrity.py
        - src/steerfuse/bags/reader.py
        - src/steerfuse/bags/ros1_linear.py
        - src/steerfuse/bags/storage_check.py
        - src/steerfuse/bags/types.py
        - src/steerfuse/closedloop/__init__.py
        - src/steerfuse/closedloop/drivers.py
        - src/steerfuse/closedloop/geometry.py
        - src/steerfuse/closedloop/loop.py
        - src/steerfuse/closedloop/metrics.py
        - src/steerfuse/closedloop/plots.py
        - src/steerfuse/closedloop/row.py
        - src/steerfuse/closedloop/sensors.py
        - src/steerfuse/commands/__init__.py
        - src/steerfuse/commands/_common.py
        - src/steerfuse/commands/drive.py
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
      - pipelines/closed-loop/params.yaml:
          - study
    outs:
      - ${paths.reports}/closed-loop.md:
          cache: false
      - ${paths.reports}/closed-loop.csv:
          cache: false
      - ${paths.reports}/closed-loop.png:
          cache: false
