# steerfuse parameters: every tunable of the pipeline lives here (validated by steerfuse.config).

paths:
  bags: data/bags
  dataset: data/dataset

topics:
  scan: /scan
  events: /dvs/events
  camera_info: /dvs/camera_info
  ackermann: /vesc/high_level/ackermann_cmd_mux/input/nav_1
  servo: /vesc/sensors/servo_position_command
  odom: /vesc/odom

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
sequences: []

sim:
  format: ros1

# --- extract: extraction section
extract:
  downscale: 1

# --- model: network section
model:
  backbone: efficientnet_b0   # efficientnet_b0 | resnet18 | resnet34 (component ablation)
  fusion_on: pooled           # pooled (paper: blocks see 1x1 maps) | grid (last feature grid)
  encoder_dropout: 0.75       # after the stem, every backbone stage and the pooling
  fusion_dropout: 0.75        # after the fusion block
  decoder_dropout: 0.5        # between the decoder's linear layers
  latent_rank: 16             # r of the paper's block (ours)
  fpn_sensor_dropout: 0.0     # FPN-Fusion sensor dropout on the depth input (0 = off)
  lidar_weights: null         # optional local torchvision state dict of the backbone
  event_weights: null
