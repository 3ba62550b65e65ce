# expect: task.path.waypoints: a path needs at least 2 waypoints, got 1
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
task:
  path:
    polygon: [[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]]
    waypoints: [[0, 0, 2]]  # <-
    speed: 1.0
