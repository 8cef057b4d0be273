# The closed-loop study: each exported row of the main pipeline steers the simulated car
# over the `drive:` start set of the main params.yaml (tracks and seeds not used for
# training), the expert (the recordings' pure pursuit) through the same loop beside them.
# steerfuse reads this file on top of the main params.yaml (`extends`); DVC reads the keys
# written here.
#
#   dvc repro pipelines/closed-loop/dvc.yaml       # after the main pipeline's export stages
#   steerfuse drive --model exports/ours.onnx --params pipelines/closed-loop/params.yaml
extends: ../../params.yaml

paths:
  # its own folders: the main pipeline's report depends on the whole metrics/ and plots/
  metrics: pipelines/closed-loop/metrics  # metrics/drive/NAME.json
  plots: pipelines/closed-loop/plots      # plots/drive/NAME/{trajectory,steering}.png
  reports: reports        # reports/closed-loop.{md,csv,png}

export:
  out_dir: exports        # the main pipeline's exports/NAME.onnx

tracking:
  experiment: closed-loop

study:
  kind: closedloop
  title: "Closed loop: does the exported model drive the car?"
  variants: [event, lidar, output, ramnet, fpn, efnet, drfuser, cmx, renet, safusion, ours]
