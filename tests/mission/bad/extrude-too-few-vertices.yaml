# expect: task.sweep.volume[1].extrude.outline: a polygon needs at least 3 vertices, got 2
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
      - extrude:
          outline: [[0, 5], [2.5, 5]]  # <-
          from: 10
          to: 60
    axis: x
    speed: 1.5
    start: 10
    end: 60
