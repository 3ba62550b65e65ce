# A 60 x 40 m wheat plot 50 m north-east of PX4 SITL's default origin (47.397742 N,
# 8.545594 E), its long side 15 degrees north of east, surveyed by 3 quadrotors.
# `gcs-swarm check missions/examples/rectangular-plot.yaml` validates it;
# `gcs-swarm plan ... --out DIR` previews the lanes; `gcs-swarm fly ...` flies it.
#
# - field: read from a Google Earth KML file (fields/rectangular-plot.kml, a <Polygon> with
#   lon,lat,alt coordinates), path relative to this file.
# - origin: not given, so the mission frame (local ENU metres) is centred on the field's first
#   vertex at ground_alt (488 m AMSL); initial_positions are metres in that frame.
# - camera: a 1" 20 MP sensor (13.2 mm wide, 8.8 mm lens, 5472 px): at 5 m AGL the ground
#   footprint is 13.2 x 5 / 8.8 = 7.5 m and the GSD 7.5 / 5472 = 0.14 cm/px (QGroundControl's
#   camera calculator). With side_overlap 0.2 the 3 vehicles sweep 3 x 7.5 x 0.8 = 18 m per
#   lane; heading 75 (lanes along the plot's long side) needs 3 lanes across its 40 m.
# - control: the repulsive law (eq. 37), |K| = 3.46 m/s <= max_speed; speed 1.5 < k = 2.
name: rectangular-plot
frame: geodetic
seed: 11
duration: 240
vehicles:
  count: 3
  initial_positions: [[0, -6, 0], [5, -6, 0], [10, -6, 0]]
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
    field: {file: fields/rectangular-plot.kml}
    ground_alt: 488
    altitude: 5
    camera: {sensor_width: 13.2, focal_length: 8.8, image_width: 5472}
    side_overlap: 0.2
    heading: 75
    speed: 1.5
    headland: 0.0
    max_accel: 0.5
    ceiling: 120
end_action: land
