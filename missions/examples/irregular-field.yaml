# An irregular, non-convex field (~85 x 70 m, a notch in its north-east) 130 m west of PX4
# SITL's default origin, with a pond to skip and a tree to keep away from; 3 quadrotors.
#
# - field: the survey polygon of a QGroundControl plan (fields/irregular-field.plan, mission
#   item 2, complexItemType "survey"), as exported from QGC's Plan view.
# - exclusions: the pond, a GeoJSON Feature selected by its properties.name.
# - obstacles: a 5 m tree; the lanes keep out of it plus `inflate` metres.
# - origin: given (the field's south-west corner, ground at 488 m AMSL); initial_positions are
#   ENU metres about it.
# - camera: a 6 m ground footprint at 6 m AGL (a 53 degree FOV); side_overlap 0.2: the team
#   sweeps 3 x 6 x 0.8 = 14.4 m per lane. heading auto: the planner picks it.
name: irregular-field
frame: geodetic
origin: {lat: 47.3982816, lon: 8.5440045, alt: 488}
seed: 5
duration: 600
vehicles:
  count: 3
  initial_positions: [[5, -8, 0], [10, -8, 0], [15, -8, 0]]
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 20.0
  endurance: 1200
control:
  law: repulsive
  gains: [2.0, 2.0, 2.0]
  repulsion: {gains: [1, 1, 1], distance: 0.5}
  rate_hz: 20
  setpoint: velocity
task:
  survey:
    field: {file: fields/irregular-field.plan}
    exclusions:
      - {file: fields/pond.geojson, name: pond}
    obstacles:
      - {at: [47.3984165, 8.5447992], height: 5, inflate: 2}
    altitude: 6
    camera: {footprint: 6.0}
    side_overlap: 0.2
    heading: auto
    speed: 1.5
    headland: 1.0
    max_accel: 0.5
end_action: land
