# expect: task.survey.side_overlap: must be <= 0.9, got 70 (a fraction: 0.7 for 70 %)
name: bad
frame: geodetic
duration: 300
vehicles:
  count: 3
  initial_positions: [[0, -5, 0], [4, -5, 0], [8, -5, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 20.0
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
task:
  survey:
    field:
      - [47.3978, 8.5457]
      - [47.3978, 8.546496]
      - [47.39816, 8.546496]
      - [47.39816, 8.5457]
    altitude: 5
    camera: {footprint: 6.0}
    side_overlap: 70  # <-
    heading: auto
    speed: 1.5
