# dagger: behaviour cloning (round 0), then DAgger rounds 1..dagger.rounds. Each round is a
# folder of dagger.out_dir holding its recordings, dataset, model, export and closed-loop
# metrics; a round's steps are the ordinary steerfuse commands, run by `steerfuse dagger`
# (the deps before the generated block are those commands' sources). Round k needs round
# k-1's model, and DVC's templating cannot chain a variable number of stages, so rounds
# 1..N are one stage. Paths are relative to the repository root (wdir).
stages:
  bc:
    wdir: ../..
    cmd: steerfuse dagger --round 0 --params pipelines/dagger/params.yaml
    deps:
      - ${paths.bags}
      - src/steerfuse/commands/extract.py
      - src/steerfuse/commands/train.py
      - src/steerfuse/commands/export.py
      - src/steerfuse/commands/drive.py
      - src/steerfuse/export
      - src/steerfuse/models
      - src/steerfuse/training
      # source: python -m steerfuse.devtools.dvc_deps --write
      - src/steerfuse/__init__.py
      - src/steerfuse/atomic.py
      - src/steerfuse/bags
      - src/steerfuse/closedloop
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/dagger.py
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/preprocess
      - src/steerfuse/runtime
      - src/steerfuse/sim
      - src/steerfuse/tracking
    params:
      - dagger
      - drive
      - sim
      - sequences
      - extract
      - model
      - train
      - export
      - topics
      - calibration
      - pipelines/dagger/params.yaml:
          - paths
          - dagger
          - tracking
    outs:
      - ${dagger.out_dir}/bc

  rounds:
    wdir: ../..
    cmd: steerfuse dagger --from 1 --params pipelines/dagger/params.yaml
    deps:
      - ${paths.bags}
      - ${dagger.out_dir}/bc
      - src/steerfuse/commands/extract.py
      - src/steerfuse/commands/train.py
      - src/steerfuse/commands/export.py
      - src/steerfuse/commands/drive.py
      - src/steerfuse/export
      - src/steerfuse/models
      - src/steerfuse/training
      # source: python -m steerfuse.devtools.dvc_deps --write
      - src/steerfuse/__init__.py
      - src/steerfuse/atomic.py
      - src/steerfuse/bags
      - src/steerfuse/closedloop
      - src/steerfuse/commands/__init__.py
      - src/steerfuse/commands/_common.py
      - src/steerfuse/commands/dagger.py
      - src/steerfuse/config
      - src/steerfuse/data
      - src/steerfuse/errors.py
      - src/steerfuse/preprocess
      - src/steerfuse/runtime
      - src/steerfuse/sim
      - src/steerfuse/tracking
    params:
      - dagger
      - drive
      - sim
      - sequences
      - extract
      - model
      - train
      - export
      - topics
      - calibration
      - node.watchdog_timeout_s
      - node.deadline_s
      - runtime
      - pipelines/dagger/params.yaml:
          - paths
          - dagger
          - tracking
    outs:
      - ${dagger.out_dir}/rounds
    metrics:
      - ${paths.metrics}/dagger.json:
          cache: false
