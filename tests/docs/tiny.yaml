# The docs test's profile: the whole main pipeline (`dvc repro`) in a few minutes on 2 cores,
# so that every command of README.md and docs/ runs on real outputs. Not for results.
extends: ../../params.yaml
sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 2.5, track: oval}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 2.0, track: hall}
sim:
  controller: {idle_start_s: 0.2, idle_end_s: 0.2}
  renderer: {max_px_per_render: 4.0}
extract:
  downscale: 8
  cleansing: {trim_start_s: 0.1, trim_end_s: 0.1}
train:
  variants: [lidar, ours]
  epochs: 1
  max_train_pairs: 16
  batch_size: 8
  eval_batch_size: 16
  normalisation: {stats_pairs: 16}
  progress: lines
tracking: {enabled: false}   # MLflow's logging is not what the docs' commands test
runtime:
  repetitions: 10
  warmup: 1
  bench_block: 5
  torch_eager: false
movie:
  clip_start_s: 0.2
  clip_duration_s: 0.5
drive:
  tracks:
    - {track: oval, seed: 201}
  lap_time_limit_s: 2.0
  openloop_duration_s: 1.0
robustness:
  rotation_axes: [roll]
  rotation_deg: [0.0, 1.0]
  translation_axes: [z]
  translation_cm: [0.0, 1.0]
  lidar_beam_dropout: [0.5]
  max_test_pairs: 8
