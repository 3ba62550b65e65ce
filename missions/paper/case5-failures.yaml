# Paper case 5 (section 6.2, figures 10-11): robustness. 9 vehicles sweep case 3/4's U-shaped
# volume with the bounded law; 4 of them fail during the sweep and the 5 survivors
# re-partition F(t) at once (only the failed vehicle's neighbours' cells change).
# Every key is documented in case2-barrier-bounded.yaml's header.
#
# Choices (the paper shows the failures in figure 10 e, g, i, k and names t = 21 s for one):
# - failures at 13, 21, 26 and 31 s of task time, all during the 33.3 s sweep (x = 10..60 at
#   g0 = 1.5 m/s), of vehicles 2, 5, 7 and 9 (system ids; 1-based like initial_positions).
#   `simulate` removes them from the partition at those times; `fly` on the built-in
#   simulator kills them there (motors off and MAVLink silent, MAV_CMD_INJECT_FAILURE), so
#   the coordinator detects each loss by its heartbeat timeout like a real one.
# - start positions: a 3 x 3 grid, 2 m apart on the ground (take-off is staggered by the
#   coordinator; no two vehicles start closer than the repulsion distance).
# - control and volume as case 4 (K = diag(2.5, 0.5, 0.5), gamma = 2, u_max = 2.6 m/s,
#   r_s = 6 m, r_c = 12 m); duration 50 s: the sweep then 17 s of holding at x = 60.
name: case5-failures
frame: local
seed: 7
duration: 50
vehicles:
  count: 9
  initial_positions: [[0, 3, 0], [2, 3, 0], [4, 3, 0], [0, 5, 0], [2, 5, 0], [4, 5, 0],
                      [0, 7, 0], [2, 7, 0], [4, 7, 0]]
  max_speed: 2.6
  sensing_range: 6.0
  comm_range: 12.0
control:
  law: bounded
  gains: [2.5, 0.5, 0.5]
  gamma: 2.0
  rate_hz: 20
task:
  sweep:
    volume:
      - box: {min: [10, 0, 0], max: [60, 10, 5]}      # S1
      - box: {min: [10, 0, 5], max: [60, 2.5, 10]}    # S2
      - box: {min: [10, 7.5, 5], max: [60, 10, 10]}   # S3
    axis: x
    speed: 1.5
    start: 10
    end: 60
failures:
  - {vehicle: 2, kill_at: 13.0}
  - {vehicle: 5, kill_at: 21.0}
  - {vehicle: 7, kill_at: 26.0}
  - {vehicle: 9, kill_at: 31.0}
end_action: land
