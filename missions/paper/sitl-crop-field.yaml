# Paper section 8.3 (figures 19-25): 3 quadrotors survey a 32 x 40 m crop field at 2 m.
# `gcs-swarm fly missions/paper/sitl-crop-field.yaml` flies it on the built-in simulator.
# Every key is documented in case2-barrier-bounded.yaml's header.
#
# Choices (the paper gives the field, F(0), g0, |v| <= 3.5 m/s and the tracking gains):
# - task: a `path`: F(0) = [0, 8] x [0, 2] at z = 2 m translated along a lawn-mower of four
#   north/south strips 8 m apart (x = 0..8, 8..16, 16..24, 24..32), y from 0..2 to 38..40.
#   max_accel = 0.5 m/s^2: each rest-to-rest leg costs 2 s more than length/g0, so a strip
#   (38 m) plus the step to the next one (8 m) takes 50 s, the paper's turn spacing
#   (turns at about 60, 110, 160 s of its mission time, which includes ~15-20 s of take-off;
#   here the step to the next strip is at task time 40-50, 90-100 and 140-150 s).
# - footprint_width = 4 m: the square ground footprint of a downward camera at 2 m
#   (90 degree FOV); F's 8 m width is shared by 3 cells of 2.7 m, so neighbouring swaths
#   overlap and the coverage of the field computed from trajectory.csv reaches >= 0.99.
# - control: the repulsive law (eq. 37) with K = diag(2, 2, 2) (|K| = 3.46 <= 3.5 m/s, the
#   paper's speed limit; g0 = 1 < k = 2), gamma = 1, Lij = I and d_c = 0.5 m. `setpoint`
#   picks what fly sends; the paper's own form is `attitude` with the section-8 tracking
#   gains below (L1, L2, Lij, mu1, mu2 exactly as printed).
# - sensing_range r_s = 2 m (used only where no footprint applies), comm_range 10 m.
# - duration = 190 s: 4 x 40 s strips + 3 x 10 s steps; F(t) stops at the last waypoint.
name: sitl-crop-field
frame: local
seed: 7
duration: 190
vehicles:
  count: 3
  initial_positions: [[1, -3, 0], [4, -3, 0], [7, -3, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 10.0
  footprint_width: 4.0
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  gamma: 1.0
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
  setpoint: velocity
  tracking: {l1: [2, 2.5, 3], l2: [2.5, 3, 4], lij: [1, 1, 1], mu1: 2, mu2: 1.5}
task:
  path:
    polygon: [[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]]
    waypoints: [[0, 0, 2], [0, 38, 2], [8, 38, 2], [8, 0, 2], [16, 0, 2], [16, 38, 2],
                [24, 38, 2], [24, 0, 2]]
    speed: 1.0
    max_accel: 0.5
    field: [[0, 0, 0], [32, 0, 0], [32, 40, 0], [0, 40, 0]]
end_action: land
