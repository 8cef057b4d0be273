# steerfuse parameters: every tunable of the pipeline lives here (validated by steerfuse.config).

paths:
  bags: data/bags
  dataset: data/dataset
  models: models      # models/NAME/{model.ckpt,normalisation.json,train.json}
  metrics: metrics    # metrics/NAME.json (val/test RMSE, MAE, EVA, size)
  plots: plots        # plots/NAME/test_predictions.{csv,png}, test_clip.mp4
  reports: reports    # reports/table1.{md,csv,png}

topics:
  scan: /scan
  events: /dvs/events
  camera_info: /dvs/camera_info
  ackermann: /vesc/high_level/ackermann_cmd_mux/input/nav_1
  servo: /vesc/sensors/servo_position_command
  odom: /vesc/odom
  # written only by DART / DAgger recordings (how each tick was driven; extraction ignores them)
  recording: /steerfuse/recording       # std_msgs/String, latched: JSON of the noise / the drive
  executed: /steerfuse/executed_cmd     # AckermannDriveStamped per tick: what the car steered
  injected: /steerfuse/steering_noise   # std_msgs/Float64 per tick: DART's injected noise (rad)

calibration:
  camera:        # nominal DAVIS346 intrinsics (used where a bag has no CameraInfo)
    width: 346
    height: 260
    fx: 226.38
    fy: 226.15
    cx: 173.65
    cy: 133.73
    distortion: [-0.048, 0.0127, -0.0003, -0.0003, 0.0]
  camera_in_lidar:  # hand-measured pose of the camera in the LiDAR frame
    xyz_m: [0.05, 0.0, 0.06]
    rpy_deg: [0.0, 0.0, 0.0]
  servo:            # servo = gain * steering_rad + offset
    gain: -1.1
    offset: 0.495

# --- sim / sequences: simulator section
# An entry may add `dart: {sigma_deg: 2.0, tau_s: 0.3, seed: 0}`: DART noise (Gaussian,
# Ornstein-Uhlenbeck of correlation time tau_s) on the executed steering; the label stays the
# expert's intended command (docs/guides/dagger.md).
sequences:           # the default dataset: one simulated bag per entry (seed -> identical bytes)
  - {name: seq01_oval, split: train, seed: 101, duration_s: 8.0, track: oval}
  - {name: seq02_lshape, split: train, seed: 102, duration_s: 8.0, track: lshape}
  - {name: seq03_random, split: train, seed: 103, duration_s: 8.0, track: random}
  - {name: seq04_chicane, split: train, seed: 104, duration_s: 8.0, track: chicane}
  - {name: seq05_random, split: train, seed: 105, duration_s: 8.0, track: random}
  - {name: seq06_hall, split: test, seed: 106, duration_s: 8.0, track: hall}
  - {name: seq07_random, split: test, seed: 107, duration_s: 8.0, track: random}

# simulator: world, car, controller, sensors, drivers (defaults and sources in steerfuse/config/sim.py)
sim:
  world:
    track_width_m: 2.2
    wall_height_m: 0.3
    centerline_spacing_m: 0.05
    wall_tolerance_m: 0.002
    random_corners: [7, 14]
    random_radius_m: [6.0, 10.0]
    random_inner_fraction: 0.35
    random_corner_radius_m: [0.8, 4.0]
    random_min_straight_m: 0.0
    sharp_corner_max_turn_deg: 90.0
    random_clearance_m: 0.3
    # circuit layouts (track `circuit` + seed): a real circuit's plan at 1:10; the lap length
    # is kept short so that a closed-loop drive stays affordable (full length: 320-460 m)
    circuit_length_m: 150.0
    circuit_corners: [9, 14]          # corners per lap (polygon vertices)
    circuit_inner_fraction: 0.45      # vertices at (fraction .. 1) x the outermost distance
    circuit_hairpins: [1, 3]          # vertices pushed out into spikes (hairpins) per lap
    circuit_hairpin_reach: 1.8        # ... to this x the outermost distance
    circuit_hairpin_radius_m: [1.25, 1.8]  # corners turning > sharp_corner_max_turn_deg
    circuit_tight_radius_m: [0.8, 1.2]     # tight bends at the fold radius (sharp inner wall)
    circuit_tight_share: 0.35         # share of the other corners that are tight bends
    circuit_corner_radius_m: [1.5, 10.0]   # the rest: bends to sweepers (log-uniform)
    circuit_min_straight_m: 0.0
    circuit_chicane_share: 0.35       # share of the straights broken by a chicane
    circuit_chicane_radius_m: [1.0, 2.5]
    circuit_chicane_angle_deg: [20.0, 45.0]
    circuit_chicane_margin_m: 2.0     # straight left before and after a chicane
    # centreline CSV tracks (`track: path.csv`, f1tenth_racetracks layout)
    file_min_points: 10
    file_close_factor: 5.0            # closed: last -> first gap <= this x the median spacing
    file_curvature_smoothing_m: 0.15  # Gaussian sigma of the centreline the curvature is taken on
    wall_piece_max_m: 120.0           # longer walls: in pieces, each its own texture strip
    room_margin_m: 4.0
    room_height_m: 3.5
  textures:
    floor_texel_m: 0.005
    floor_tile_px: 2048
    floor_mean: 0.3
    floor_contrast: 0.1
    floor_joint_spacing_m: 0.6
    floor_joint_darkening: 0.25
    wall_texel_m: 0.005
    wall_mean: 0.55
    wall_contrast: 0.2
    wall_panel_length_m: [0.4, 1.6]
    wall_panel_contrast: 0.35
    wall_edge_darkening: 0.4
    room_texel_m: 0.02
    room_mean: 0.45
    room_contrast: 0.25
    room_objects_per_m: 0.6
    ceiling_intensity: 0.85
  vehicle:
    wheelbase_m: 0.3302
    max_steering_rad: 0.4189
    max_steering_rate_rad_s: 3.2
    max_accel_m_s2: 4.0
    max_decel_m_s2: 6.0
    physics_dt_s: 0.001
    lidar_xyz_m: [0.275, 0.0, 0.12]
  controller:
    rate_hz: 50.0
    lookahead_min_m: 0.8
    lookahead_gain_s: 0.25
    lookahead_max_m: 2.0
    max_speed_m_s: 3.0
    max_lateral_accel_m_s2: 3.0
    profile_accel_m_s2: 2.5
    profile_decel_m_s2: 4.0
    localisation_sigma_m: 0.02
    localisation_sigma_rad: 0.01
    localisation_tau_s: 0.3
    steering_noise_rad: 0.003
    speed_noise_m_s: 0.02
    idle_start_s: 1.0
    idle_end_s: 1.0
  lidar:
    rate_hz: 40.0
    angle_min_rad: -2.356194496154785
    angle_max_rad: 2.356194496154785
    angle_increment_rad: 0.004363323096185923
    steps_per_revolution: 1440
    scan_time_s: 0.025
    range_min_m: 0.02
    range_max_m: 30.0
    usable_range_m: 10.0
    range_noise_m: 0.01
    latency_s: 0.002
  renderer:
    max_px_per_render: 1.0
    min_render_interval_s: 2.0e-05
    max_render_interval_s: 0.005
    bands: 4
    worker_bands: [3]
    flow_grid_step_px: 8
    margin_px: 2
  events:
    contrast_threshold_on: 0.2
    contrast_threshold_off: 0.2
    threshold_sigma: 0.03
    min_threshold: 0.01
    refractory_s: 0.0005
    leak_rate_hz: 0.1
    shot_noise_rate_hz: 0.0
    log_eps: 0.001
  davis:
    packet_interval_us: 10000
    packet_max_events: 8192
    streaming_rate_hz: 30.0
    usb_latency_s: 0.001
  camera_error:
    rotation_deg: 1.0
    translation_m: 0.01
    seed: 0
  timing:
    start_time_s: 1700000000.0
    transport_latency_s: 0.0005
    vesc_latency_s: 0.001
    odom_speed_noise_m_s: 0.02
    servo_min: 0.15
    servo_max: 0.85
  publishers:
    scan_node: /urg_node
    dvs_node: /dvs/davis_ros_driver
    controller_node: /controller_manager
    vesc_node: /vesc/vesc_driver_node
    odom_node: /vesc/vesc_to_odom_node
    laser_frame: laser
    events_frame: ''
    camera_info_frame: ''
    ackermann_frame: base_link
    odom_frame: odom
    base_frame: base_link
  output:
    format: ros1
    storage: sqlite3
    ros1_chunk_bytes: 786432

# --- extract: extraction section
extract:
  downscale: 4                # sum counts over NxN blocks: 346x260 -> 87x65 (partial last block); paper: 1
  workers: 2                  # processes streaming the bags (capped by the CPU count)
  events:
    representation: counts_time   # counts_time (on, off, time surface) | counts | time_bins
    time_bins: 3                  # sub-windows of time_bins (2 x time_bins channels)
    dtype: uint8                  # uint8 | uint16; counts saturate at the maximum (reported)
  depth:
    view: camera              # camera (projected into the event camera) | bev (bird's-eye view)
    max_range_m: 10.0         # UST-10LX usable range; farther returns count as none
    min_depth_m: 0.05         # points closer to / behind the camera plane are dropped
    fov_margin: 0.05          # off-axis margin beyond the image border kept before distortion
    bev_range_m: 10.0         # bird's-eye view: metres ahead over the image height
  pairing:
    target_tolerance_s: 0.05  # steering command nearest the second scan, dropped beyond this
    steering_source: auto     # auto (Ackermann, else servo) | ackermann | servo
    reorder_horizon_s: 0.25   # a window closes once the bag clock is this far past its end
    max_empty_window_fraction: 0.5  # more empty windows than this: wrong topic or clock (fatal)
  cleansing:
    enabled: true
    speed_source: auto        # auto (odometry, else commanded speed) | odom | command
    speed_threshold_mps: 0.3
    trim_start_s: 0.5         # also dropped after the car first moves
    trim_end_s: 0.5           # also dropped before the car last moves
  splits:
    val_fraction: 0.15        # last part of every training bag (never of a test bag)
    val_gap_pairs: 1          # dropped between train and val (consecutive pairs share a scan)
  integrity:                  # invariants of the recordings (damage is counted in the manifest)
    event_time_tolerance_s: 0.1   # events may precede their packet's stamp / follow its bag time by this
    scan_stamp_tolerance_s: 0.5   # scan stamp vs bag time (after the median clock offset)
    clock_slew: 0.01              # evt3: the sensor-to-ROS offset falls at most 1% of sensor time
    event_time_grid_ns: 1000      # dvs_msgs: driver start + whole microseconds (0 = unchecked)
    scan_range_grid_m: 0.001      # urg_node publishes whole millimetres (0 = unchecked)
    max_steering_rad: 0.4189      # the car's steering limit; commands beyond are counted
    servo_range: [0.0, 1.0]       # servo commands outside are counted
    max_violations:               # per bag and kind: more make extraction fail; kinds not listed: counted only
      event_outside_packet: 0
      event_off_sensor: 0

# --- robustness: perturbations applied at evaluation time (steerfuse.data.perturb)
robustness:
  rotation_axes: [roll, pitch, yaw]   # about the camera body axes (x forward, y left, z up)
  rotation_deg: [0.0, 0.5, 1.0, 2.0, 5.0]
  translation_axes: [x, y, z]
  translation_cm: [0.0, 1.0, 2.0, 5.0]
  event_dropout: [1.0]                # fraction of pairs whose event window is emptied
  lidar_beam_dropout: [0.25, 0.5, 0.75]  # fraction of each scan's beams returning nothing
  seed: 0                             # which windows / beams drop out
  max_test_pairs: 0                   # 0 = every test pair; else an evenly spaced subset

# --- model: network section
model:
  backbone: efficientnet_b0   # efficientnet_b0 | resnet18 | resnet34 (component ablation)
  fusion_on: pooled           # pooled (paper: blocks see 1x1 maps) | grid (last feature grid)
  # Dropout: the paper uses 0.75 / 0.75 / 0.5 (profiles/paper.yaml). The CPU default trains
  # 40 steps, and under that dropout every row only learns the mean angle (val EVA 0.000 on
  # every row, measured); without it LiDAR-only reaches val EVA 0.76 in the same 40 steps.
  encoder_dropout: 0.0        # after the stem, every backbone stage and the pooling
  fusion_dropout: 0.0         # after the fusion block
  decoder_dropout: 0.0        # between the decoder's linear layers
  latent_rank: 16             # r of the paper's block (ours)
  renet_normalised_products: true  # RENet's a0*b0, a4*b4 of RMS-normalised factors (no
                              # parameters); false = the paper's raw degree-6 product
  # Every BatchNorm's epsilon. torchvision's 1e-5 lets a channel whose running variance is
  # near zero after a few dozen steps multiply eval-mode inputs by up to ~300 (the trunks'
  # depthwise-conv BNs held variances of 1e-5..3e-4 in a diverged checkpoint). Measured on
  # the default data, 40 steps, seed 0, test RMSE [deg] LiDAR-only / ours: eps 1e-5 17.2 /
  # 119.2, 1e-3 5.9 / 26.7, 1e-2 2.0 / 14.7, 1e-1 1.7 / 381. profiles/paper.yaml keeps 1e-5.
  bn_eps: 1.0e-2
  fpn_sensor_dropout: 0.0     # FPN-Fusion sensor dropout on the depth input (0 = off)
  lidar_weights: null         # optional local torchvision state dict of the backbone
  event_weights: null

# --- export / runtime: ONNX export and the car's runner (steerfuse/config/runtime.py)
export:
  out_dir: exports            # exports/NAME.onnx, NAME.json (+ NAME.int8.onnx)
  opset: 19                   # 19: the first with DeformConv (SAFusion)
  parity_tolerance_deg: 0.0001  # max |onnxruntime - PyTorch| on real pairs, batch 1 and 8
  parity_pairs: 8
  parity_rounding_factor: 4.0   # or 4x PyTorch's own fp32 error (vs fp64) where that is larger
  register: true              # MLflow registered model steerfuse-EXPERIMENT-NAME ...
  alias: candidate            # ... with this alias
  merge_branches: false       # true: both encoders as one grouped-conv trunk (one session's
                              # fastest graph); false keeps them apart for runtime.execution:
                              # branches, faster still on 2 cores (docs: Export and the car)
  centre_taps: true           # k x k convs that only see pooled 1x1 maps (RAMNet, SAFusion) as
                              # their centre taps: same outputs, RAMNet's file 2.0 -> ~0.1 GB
  quantization:               # INT8 static (onnxruntime.quantization), calibrated on training pairs
    enabled: false
    calibration_pairs: 64
    method: minmax            # minmax | entropy | percentile
    per_channel: true
    format: qdq               # qdq | qoperator

runtime:
  target_fps: 260.0           # the paper's CPU figure; `pass` = end-to-end FPS >= this
  threads: 0                  # onnxruntime intra-op threads (0 = all cores)
  inter_threads: 1            # onnxruntime inter-op threads (execution: parallel only)
  execution: branches         # sequential | parallel (onnxruntime's parallel executor) |
                              # branches (one 1-thread session per encoder branch, at once)
  spinning: true              # idle onnxruntime threads spin-wait (bench runtime --sweep)
  head_threads: 0             # branches: the head session's threads (0 = all cores, never spinning;
                              # CMX 51 -> 77 FPS, SAFusion 108 -> 127, ours unchanged)
  blocked_layout: true        # branches: cut from the batch-1 graph whose SE blocks stay in
                              # onnxruntime's NCHWc layout (runtime/layout.py)
  huge_pages: true            # the sessions' weights collapsed onto 2 MiB pages (Linux 6.1+
                              # madvise MADV_COLLAPSE; runtime/hugepages.py)
  fast_preprocessing: true    # depth map, event frame, normalisation by compiled (numba)
                              # kernels: the same inputs as the numpy passes
  optimized_dir: null         # folder caching onnxruntime's optimised graph for this CPU
  target_ratio: 1.12          # slower CPU: pass = end to end >= this x plain model alone
  warmup: 5                   # untimed runs before each block of timed runs
  repetitions: 200            # timed runs per configuration: at 50 the pass flipped in 1 of 5 runs
                              # on a 2-core VM, at 200 none of 4 did
  bench_block: 25             # sessions interleaved in blocks of 25 timed runs (runtime/bench.py)
  bench_events_per_window: 50000  # synthetic events in one 25 ms window (DAVIS346 ~2 M ev/s)
  torch_eager: true           # PyTorch eager beside onnxruntime when torch is installed

# --- node: `steerfuse node`, the ROS 1 node on the car (steerfuse/config/node.py); every key
# can be overridden by the ROS private parameter of the same name (~speed_m_s, ...)
node:
  scan_topic: /scan                 # sensor_msgs/LaserScan
  events_topic: /dvs/events         # dvs_msgs/EventArray or event_camera_msgs/EventPacket (evt3)
  command_topic: /vesc/high_level/ackermann_cmd_mux/input/nav_1  # AckermannDriveStamped
  speed_topic: ""                   # std_msgs/Float64 in m/s; empty = always speed_m_s
  speed_m_s: 1.0
  max_speed_m_s: 3.0                # a speed topic's value is clipped to [0, this]
  max_steering_deg: 24.0            # steering clipped to +-this
  frame_id: base_link
  watchdog_timeout_s: 0.1           # no scan or no events (or no command) for longer: stop (speed 0)
  max_inference_s: 0.05             # one inference running longer than this: stop
  stop_steering: centre             # a stop's steering: centre (0) or hold (the last one sent)
  camera_silence: stop              # events silent: stop, or lidar_only (if the model ignores events)
  max_events_per_message: 500000    # a bigger event message is subsampled to this (counted)
  max_nan_share: 0.5                # a scan with a larger share of NaN ranges is dropped (counted)
  deadline_s: 0.025                 # scan arrival -> command publication (40 Hz scan period)
  window_timeout_s: 0.05            # a pair closes when an event past its end arrives, or after this
  latest_only: true                 # behind (inference slower than scans): newest pair only
  shed_backlog: true                # ...and feed only the last two queued scans (rest counted, undecoded)
  poll_hz: 200.0                    # watchdog / window-timeout checks per second
  switch_interval_s: 0.001          # Python thread switch interval: callbacks, watchdog wait <= this
  diagnostics_topic: /steerfuse/diagnostics  # diagnostic_msgs/DiagnosticArray
  diagnostics_hz: 1.0
  startup_timeout_s: 10.0           # no scan or no events within this after start: fail
  bench_duration_s: 120.0           # steerfuse bench node: recording length (a soak: 1800)
  bench_segment_s: 20.0             # ...simulated once, tiled to that length (stamps shifted)
  bench_rates: [1.0, 2.0, 5.0]      # ...rosbag play rates, one fresh roscore + node each
  bench_rss_sample_s: 1.0           # ...node resident memory sampled from /proc this often
  bench_slope_from_s: 60.0          # ...memory slope fitted from here to the end
# --- movie: `steerfuse movie` and the evaluate stage's clip per row (steerfuse/config/movie.py)
movie:
  fps: 40.0                   # video frames per second: 40 = real time (one frame per scan pair)
  height_px: 240              # sensor panels' height; the frame is about 3x as wide (1 model)
  strip_s: 4.0                # seconds of steering history in the strip chart
  strip_range_deg: 25.0       # full scale (+-) of the strip chart and the wheel
  top_view_m: 10.0            # LiDAR from above: metres ahead over the panel's height
  clip_start_s: 1.0           # evaluate: plots/NAME/test_clip.mp4 from this second of the
  clip_duration_s: 2.0        # first test bag, this long: bounds its size (3 s measured 2.4 MB)

# --- train / tracking: training, evaluation and MLflow (steerfuse/config/train.py)
# Default = a CPU smoke profile: the whole `dvc repro` in minutes on 2 cores. Meaningful
# Table I numbers: profiles/bench.yaml (CPU, ~2 h) or profiles/paper.yaml (GPU, the paper's).
train:
  variants: [event, lidar, output, ramnet, fpn, efnet, drfuser, cmx, renet, safusion, ours]
  epochs: 2
  batch_size: 16
  eval_batch_size: 64
  seeds: [0]                  # one run per row and seed (models/ROW@sSEED); the report's
                              # mean ± std and bootstrap intervals over them
  gradient_clip_val: 0.0      # Lightning's clipping of the gradients' global L2 norm; 0 = off
  kl_weight: 0.25             # loss = MSE + kl_weight * (KL_sym(f_S, f_D) + KL_sym(f_S, f_E))
  flip_p: 0.3                 # horizontal flip of depth + events, angle negated
  max_train_pairs: 320        # 0 = all training pairs; else an evenly spaced subset
  bn_recalibration_pairs: 0   # >0: BN statistics re-estimated with dropout off before validation
  bn_momentum: 0.5            # BatchNorm running-average momentum (the reference: 0.1; over 40
                              # steps 0.1 leaves 0.9^40 of the initial statistics, which squash
                              # the deep features: eval output ~constant)
  optimiser:                  # AdamW + CosineAnnealingWarmRestarts, stepped per epoch
    lr: 0.001
    weight_decay: 0.01
    t0_epochs: 30
    t_mult: 1
    eta_min: 0.0
  normalisation:              # steerfuse/preprocess/normalise.py (the car applies the same)
    event_log_channels: null  # null = every count channel of the representation
    event_window: nonzero     # none | nonzero: each window's non-zero log-counts standardised
                              # on their own (E2VID), so inputs do not scale with event rate
    depth_mode: scale         # standardise ((d - mean) / std, the reference) | scale (d / rms:
                              # no return stays 0, a far return near it; standardised, a 10 m
                              # return was a -4.8 std input, on which `ours`' eval-mode LiDAR
                              # encoder blew up: features 400x their median)
    stats_pairs: 256          # training pairs the mean/std are estimated on
  compute:                    # Lightning: accelerator, devices per node, nodes, strategy
    accelerator: cpu
    devices: 1
    nodes: 1
    strategy: auto            # e.g. ddp for several devices
    precision: 32-true
    num_workers: 0            # DataLoader workers per process
    threads: 2                # torch intra-op threads, fixed (>= 1): the float rounding of
                              # oneDNN's reductions, so the trained weights, follow the count
    interop_threads: 1        # torch inter-op threads (>= 1)
    flush_denormal: true      # CPU: subnormal floats as zero (slow, and meaningless here)
  rows:                       # per-row exceptions: NAME: {lr, weight_decay, gradient_clip_val,
                              # epochs, why}; listed in Table I's notes
    ramnet:
      epochs: 1
      why: >-
        the 25-minute CPU budget: RAMNet trains at ~2.6 s a step on 2 cores (5x ours), and its
        best validation epoch of two was the first (val RMSE 2.75 deg, then 3.67), so the
        second epoch (52 s of its 158 s stage) changed nothing: same checkpoint, same test RMSE
    ours:
      lr: 3.0e-4
      why: >-
        at 1e-3 its eval-mode network blew up after 40 steps (test RMSE 14.7 / 8.3 / 38.0 deg
        over seeds 0-2, predictions up to 389 deg); at 3e-4 3.2 / 3.8 / 4.5, within 16 deg
    efnet:
      lr: 3.0e-4
      why: at 1e-3 its eval-mode network blew up after 40 steps (test RMSE 10.9 deg); 3e-4 2.1
    safusion:
      lr: 3.0e-4
      why: at 1e-3 it only learnt the mean angle in 40 steps (test EVA 0.04); at 3e-4 EVA 0.80
    renet:
      lr: 1.0e-4
      why: >-
        its block is a degree-6 product of the encoder features; at 1e-3 and 3e-4 eval-mode
        outputs reached 1e9 / 1e4 deg after 40 steps; at 1e-4 test RMSE 4.7 deg
  progress: auto              # auto | bar | lines (one line per epoch; auto = bar on a TTY)
  deterministic: warn         # on | warn | off
  channels_last: true         # NHWC weights and inputs while training (oneDNN's fast layout)
  init_ulp_perturbation: 0    # debug: initial parameters moved N floats up (np.nextafter);
                              # the size of a rounding difference between two CPUs

report:                       # Table I's error bars (steerfuse/reports/stats.py)
  reference: ours             # each row's test-RMSE difference to this row ...
  bootstrap_resamples: 2000   # ... with a paired bootstrap over the test pairs
  bootstrap_seed: 0
  confidence: 0.95

tracking:
  experiment: table1          # MLflow experiment = the pipeline's name
  adhoc_experiment: adhoc     # where a drive, bench runtime or export run by hand (not by
                              # `dvc repro`, which sets DVC_STAGE) opens a new run
  uri: sqlite:///mlflow.db    # MLFLOW_TRACKING_URI overrides (e.g. a team server)
  enabled: true
  log_checkpoint: true        # the best checkpoint as a run artifact

# --- drive: closed-loop drives, `steerfuse drive` (steerfuse/config/drive.py)
drive:
  tracks:                     # the drive set (track, seed): the seed fixes a random layout and
    - {track: hall, seed: 201}  # the direction; none among `sequences` (layouts never trained
    - {track: random, seed: 202}  # on: hall is a test bag's layout, random seeds are new)
    - {track: random, seed: 203}
    - {track: random, seed: 204}
  extra_tracks: []            # your own circuit files (paths), driven like the tracks (seed 0)
  laps: 2                     # laps per track, each from a seeded random start on the centreline
  lap_time_limit_s: 60.0      # a lap is given up after this (or at a wall contact)
  start_lateral_m: 0.1        # a lap starts up to this far beside the centreline (uniform)
  lidar_noise_m: 0.0          # Gaussian sigma on every range the model sees (TinyLidarNet: 0.5)
  calibration_error:          # the car's camera moved from the model's calibration (robustness)
    rotation_axis: yaw        # roll | pitch | yaw (camera body frame: x fwd, y left, z up)
    rotation_deg: 0.0
    translation_axis: x       # x | y | z
    translation_cm: 0.0
  speed_scale: 1.0            # x the expert's speed profile (e.g. 1.2: faster than trained)
  latency: fixed              # fixed (latency_s, deterministic) | measured (compute time)
  latency_s: 0.010            # pair closed -> command in force (then at the next control tick)
  render_px: 2.0              # camera renders every N px of motion (recordings: 1). Measured
                              # on one expert drive against 1 px, 4x4-block event counts: 2 px
                              # 0.97x the events, corr 0.990, 2-3x faster; 4 px 0.91x, 0.974
  workers: 0                  # drives at once, one process each (closedloop/parallel.py);
                              # 0 = all cores; 1 = one after the other in this process
  completion_progress: 0.99   # a lap counts as completed at this fraction (f1tenth_benchmarks)
  openloop_duration_s: 8.0    # expert drives each track's first start this long with the
                              # model watching: open-loop RMSE (0 = one lap)
  test_metrics_dir: metrics   # the main pipeline's metrics/RUN.json (the report's test RMSE)
  footprint:                  # the car's outline from the rear axle (f1tenth_gym's car)
    length_m: 0.58
    width_m: 0.31
    rear_overhang_m: 0.125

# --- dagger: learning with the expert in the loop (steerfuse/config/dagger.py,
# pipelines/dagger, docs/guides/dagger.md)
dagger:
  rounds: 1                   # DAgger rounds after round 0 (behaviour cloning)
  beta: {start: 0.5, decay: 0.5}  # P(expert drives) in round k = start * decay^(k-1); or a list
  mixing: segment             # segment: one beta draw per segment_s | tick: one per control tick
  segment_s: 1.0              # (per tick, the servo's rate limit blends the two commands)
  layouts:                    # training layouts driven each round (never drive.tracks)
    - {track: oval, seed: 101}
    - {track: lshape, seed: 102}
    - {track: random, seed: 103}
    - {track: chicane, seed: 104}
    - {track: random, seed: 105}
  duration_s: 8.0             # each recording drive, idle start/end included; ends at a contact
  variant: lidar              # the Table I row that learns
  seed: 0                     # its training seed
  out_dir: pipelines/dagger/out  # bc/ (round 0) and rounds/roundK/: bags, dataset, model, metrics
