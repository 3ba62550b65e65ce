# expect: task.survey.camera.focal_length: must be >= 1, got 0.0088 (millimetres: 8.8 for an 8.8 mm lens, not 0.0088)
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
    camera: {sensor_width: 13.2, focal_length: 0.0088, image_width: 5472}  # <-
    side_overlap: 0.2
    heading: auto
    speed: 1.5
