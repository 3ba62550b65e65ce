# Paper case 3 (section 6.1, figures 6-7): 3D sweep coverage with the linear law (eq. 16),
# K-bar = diag(0.3, 0.3, 0.3), n = 20, S = S1 u S2 u S3, g0 = 1.5 m/s along +x.
#
# The keys are documented in case2-barrier-bounded.yaml.
#
# Choices for this case (the paper gives n, K-bar, the start box, S, F(0) and g0 only):
# - The linear law is unbounded; max_speed = 8 m/s is set generously above its initial peak
#   so no clamp alters figure 7's shape (condition 26 holds: g0 = 1.5 <= 8). In steady sweep
#   the linear law trails F(t) by g0 / 0.3 = 5 m along x; gamma is not used.
# - sensing_range r_s = 6 m. Settled cells are small (75 m^2 / 20 = 3.75 m^2) and r_s = 2.5 m
#   covers every settled cell's farthest point, but the target is >= 99 % of S's volume, and
#   the vehicles spread in y and z slowly from the [0,4] x [0,4] x [0,2] start box (case 4's
#   K caps that at 0.5 m/s; case 3's rate is 0.3 /s): the U's arms (z = 5..10) for
#   x = 10..~25 go by before anyone climbs there. A kinematic check of case 4 (seed 7) measured the covered fraction of
#   S: r_s = 2 m -> 90.5 %, 2.5 -> 92.8 %, 4 -> 97.3 %, 5 -> 98.8 %, 5.5 -> 99.4 %,
#   6 -> 99.7 %; of case 3 (linear law): 2 -> 88.9 %, 3 -> 97.3 %, 4 -> 99.1 %, 5 -> 99.8 %.
#   r_s = 6 m leaves margin for both: `gcs-swarm simulate --paper-model` reports
#   coverage_fraction 0.997 for case 4 and 0.9999 for case 3 (and 0.906 for case 4 at r_s = 2 m).
#   comm_range r_c = 12 m > r_s.
# - duration = 70 s: 50 m / 1.5 m/s = 33.3 s of sweep, then the 5 m lag decays with rate
#   0.3 /s (to 1 cm in about 21 s) and the speeds fall to zero.
# - seed 7: the same start positions as the other paper cases.
name: case3-sweep-linear
frame: local
seed: 7
duration: 70
vehicles:
  count: 20
  initial_positions:
    random_box: {min: [0, 0, 0], max: [4, 4, 2]}
  max_speed: 8.0
  sensing_range: 6.0
  comm_range: 12.0
control:
  law: linear
  gains: [0.3, 0.3, 0.3]
  rate_hz: 20
task:
  sweep:
    # S = S1 u S2 u S3: the U-shaped cross-section (area 75 m^2) swept from x = 10 to 60.
    volume:
      - box: {min: [10, 0, 0], max: [60, 10, 5]}      # S1
      - box: {min: [10, 0, 5], max: [60, 2.5, 10]}    # S2
      - box: {min: [10, 7.5, 5], max: [60, 10, 10]}   # S3
    axis: x
    speed: 1.5        # g0
    start: 10         # F(0) = {(x, y, z) in S : x = 10}
    end: 60
end_action: land
