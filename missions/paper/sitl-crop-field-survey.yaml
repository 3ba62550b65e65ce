# Paper section 8.3 (figures 19-25) as a survey: 3 quadrotors at 2 m over the 32 x 40 m crop
# field, the same mission as sitl-crop-field.yaml (a hand-written lawn-mower `path`), but the
# lanes are left to the planner. Every key is documented in case2-barrier-bounded.yaml's header
# and missions/examples/rectangular-plot.yaml.
#
# - field: 0..32 x 0..40 m in the local frame (frame: local, x east, y north, metres).
# - F(0) must be the paper's 8 m wide strip: 3 x footprint x (1 - side_overlap) = 8 m with the
#   4 m square footprint of a 90 degree camera at 2 m and side_overlap 1/3
#   (3 x 4 x 2/3 = 8): 32 / 8 = 4 north/south lanes (heading 0), no headland.
# - speed g0 = 1 m/s, max_accel 0.5 m/s^2: each lane (38 m of travel for F's 2 m depth is the
#   planner's business) and step take ~2 s more than length/g0, so turns come about every
#   50 s: at about 60, 110 and 160 s of the paper's mission time (take-off included).
# - control: as sitl-crop-field.yaml (repulsive law, K = diag(2, 2, 2), |K| = 3.46 <= 3.5 m/s).
name: sitl-crop-field-survey
frame: local
seed: 7
duration: 190
vehicles:
  count: 3
  initial_positions: [[1, -3, 0], [4, -3, 0], [7, -3, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 10.0
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  gamma: 1.0
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
  setpoint: velocity
  tracking: {l1: [2, 2.5, 3], l2: [2.5, 3, 4], lij: [1, 1, 1], mu1: 2, mu2: 1.5}
task:
  survey:
    field: [[0, 0], [32, 0], [32, 40], [0, 40]]
    altitude: 2.0
    camera: {footprint: 4.0}
    side_overlap: 0.3333333333333333
    heading: 0
    speed: 1.0
    headland: 0.0
    max_accel: 0.5
end_action: land
