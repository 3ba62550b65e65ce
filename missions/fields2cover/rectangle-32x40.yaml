# Fields2Cover comparison (README "Field surveys"): the 32 x 40 m rectangle (the paper's SITL field), 8 m swath, one vehicle,
# the field in the local frame (ENU metres).
# `gcs-swarm plan` of this file gives the README's figures (tests/survey/test_fields2cover.py).
name: f2c-rectangle-32x40
frame: local
seed: 1
duration: 900
vehicles:
  count: 1
  initial_positions: [[0, 0, 0]]
  max_speed: 3.0
  sensing_range: 2.0
  comm_range: 20.0
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
task:
  survey:
    field:
      - [0, 0]
      - [32, 0]
      - [32, 40]
      - [0, 40]
    altitude: 2
    camera: {footprint: 8.0}
    side_overlap: 0.0
    heading: auto
    speed: 1.0
    max_accel: 0.5
end_action: land
