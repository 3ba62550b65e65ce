# Paper case 1 (section 6.1, figures 2-3): 3D barrier coverage with the linear law (eq. 16),
# K-bar = diag(0.3, 0.3, 0.3), n = 20 from random starts in [0,4] x [0,4] x [0,2].
#
# The keys are documented in case2-barrier-bounded.yaml.
#
# Choices for this case (the paper gives n, K-bar, the start box and the barrier only):
# - The linear law is unbounded: |u| = 0.3 |C - p| is largest at the start (about 6.1 m/s for
#   these starts, 20 m from the barrier). max_speed = 8 m/s is set generously above that so
#   no clamp alters figure 3's shape; gamma is not used by the linear law.
# - sensing_range r_s = 2 m: 20 cells share the 100 m^2 barrier; at the centroidal Voronoi
#   configuration no point of B is farther than about 1.8 m from its vehicle.
#   comm_range r_c = 8 m > r_s reaches every Voronoi neighbour on the barrier.
# - duration = 250 s: with K-bar = 0.3 the last centimetres of Lloyd's descent are slow; a
#   kinematic check reached mean |C_Vi - p_i| < 1 cm after about 190 s; `gcs-swarm
#   simulate --paper-model` ends at 5.4 mm with a peak speed of 6.1 m/s.
# - seed 7: the same start positions as the other paper cases.
name: case1-barrier-linear
frame: local
seed: 7
duration: 250
vehicles:
  count: 20
  initial_positions:
    random_box: {min: [0, 0, 0], max: [4, 4, 2]}
  max_speed: 8.0
  sensing_range: 2.0
  comm_range: 8.0
control:
  law: linear
  gains: [0.3, 0.3, 0.3]
  rate_hz: 20
task:
  barrier:
    polygon: [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
end_action: land
