# Fields2Cover comparison (README "Field surveys"): the 32 x 40 m rectangle (the paper's SITL field), 8 m swath, one vehicle,
# the same field in latitude/longitude (WGS-84) about PX4 SITL's home.
# `gcs-swarm plan` of this file gives the README's figures (tests/survey/test_fields2cover.py).
name: f2c-rectangle-32x40-geodetic
frame: geodetic
origin: {lat: 47.397742, lon: 8.545594, alt: 488}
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
      - [47.3977420000, 8.5455940000]
      - [47.3977419992, 8.5460178663]
      - [47.3981017531, 8.5460178692]
      - [47.3981017539, 8.5455940000]
    altitude: 2
    camera: {footprint: 8.0}
    side_overlap: 0.0
    heading: auto
    speed: 1.0
    max_accel: 0.5
end_action: land
