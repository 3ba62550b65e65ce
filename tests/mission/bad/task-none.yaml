# expect: task: expected exactly one of barrier, sweep, path, survey; got none
name: bad
duration: 30
vehicles:
  count: 3
  initial_positions: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
  max_speed: 2.6
  sensing_range: 2.0
  comm_range: 8.0
control:
  law: bounded
  gains: [2.5, 0.5, 0.5]
task: {}  # <-
