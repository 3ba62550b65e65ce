# expect: vehicles.initial_positions.random_box.max: max y 4.0 is below min y 5.0
name: bad
duration: 30
vehicles:
  count: 3
  initial_positions:
    random_box:
      min: [0, 5, 0]
      max: [4, 4, 2]  # <-
  max_speed: 2.6
  sensing_range: 2.0
  comm_range: 8.0
control:
  law: bounded
  gains: [2.5, 0.5, 0.5]
task:
  barrier:
    polygon: [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
