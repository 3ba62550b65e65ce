# expect: task.sweep.speed: 4.0 m/s exceeds vehicles.max_speed 2.6 m/s (condition 26)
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
  sweep:
    volume:
      - box: {min: [10, 0, 0], max: [60, 10, 5]}
      - box: {min: [10, 0, 5], max: [60, 2.5, 10]}
    axis: x
    speed: 4.0  # <-
    start: 10
    end: 60
