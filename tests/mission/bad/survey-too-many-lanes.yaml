# expect: vehicles.count: 3 vehicles sweep 2.4 m per lane: the field is 2000 m across (heading auto), 834 lanes, more than 500: too few vehicles for the region (add vehicles, fly higher or split the field)
name: bad
frame: local
duration: 300
vehicles:
  count: 3  # <-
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
    field: [[0, 0], [2000, 0], [2000, 2000], [0, 2000]]
    altitude: 5
    camera: {footprint: 1.0}
    side_overlap: 0.2
    heading: auto
    speed: 1.5
