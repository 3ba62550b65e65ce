# expect: task.survey.field: expected a list of [lat, lon] (or [x, y]) vertices, {polygon: [...]} or {file: field.geojson|.kml|.kmz|.plan}, got 5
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
    field: 5  # <-
    altitude: 5
    camera: {footprint: 6.0}
    side_overlap: 0.2
    heading: auto
    speed: 1.5
