# Paper case 2 (section 6.1, figures 4-5): 3D barrier coverage with the bounded law (eq. 17).
#
# ---------------------------------------------------------------------------------------------
# Mission file reference (every key; SI units: m, s, m/s, Hz; frame: local ENU, x east,
# y north, z up). Unknown keys, duplicate keys and wrong types are errors, never ignored.
# Physical bounds (beyond one a value is a typo): coordinates within +-100 km, lengths <= 100
# km, duration <= 86400 s, speeds <= 50 m/s, accelerations <= 100 m/s^2, gains <= 1000,
# altitudes -500..9000 m AMSL.
# `gcs-swarm check FILE` validates a file and prints `file:line: key.path: message`.
#
# name: text                 mission name used in outputs (default: the file name's stem)
# frame: local               'local' ENU metres, or 'geodetic' (field surveys only: the
#                            field and zones in latitude/longitude; see missions/examples/)
# origin: {lat, lon, alt}    optional geodetic origin of the local frame: WGS-84 degrees
#                            (-90..90, -180..180) and metres AMSL (alt default 0)
# seed: 7                    integer >= 0 (default 0): seeds everything random in the mission
# duration: 100              s of mission time to run (> 0)
# vehicles:
#   count: 20                number of vehicles n (>= 1); vehicle k has MAVLink system id k
#   initial_positions:       either a list of `count` [x, y, z] positions (m) ...
#     random_box: {min: [x, y, z], max: [x, y, z], seed: 3}
#                            ... or uniform random positions in a box: numpy
#                            default_rng(seed).uniform(min, max, (count, 3)); seed is optional
#                            and defaults to the top-level seed. min <= max on every axis.
#   max_speed: 2.6           u_max (m/s, eq. 11), > 0
#   sensing_range: 2.0       r_s (m), > 0
#   comm_range: 8.0          r_c (m, eq. 2); must exceed sensing_range (section 4)
#   footprint_width: 3.0     optional ground camera footprint width (m), > 0
# control:
#   law: bounded             linear (eq. 16) | bounded (eq. 17) | repulsive (eq. 37)
#   gains: [kx, ky, kz]      diagonal gains, each > 0: K-bar for linear, K for bounded and
#                            repulsive. For bounded, |K| (eq. 18) must not exceed max_speed.
#   gamma: 2.0               tanh slope gamma (> 0, default 1) of eq. 17/37; unused by linear
#   repulsion: {gains: [kx, ky, kz], distance: 0.5}
#                            K_ij (> 0) and d_c (m, > 0) of eq. 37; required for repulsive
#   rate_hz: 20              control rate, 1..500 Hz (default 20)
#   setpoint: velocity       what `fly` sends: velocity | position | attitude (default velocity)
#   tracking: {l1: [..], l2: [..], lij: [..], mu1: 2, mu2: 1.5}
#                            optional section-8 tracking-law gains (all > 0; defaults are the
#                            paper's SITL values L1 = diag(2, 2.5, 3), L2 = diag(2.5, 3, 4),
#                            Lij = I, mu1 = 2, mu2 = 1.5)
#   heading: auto            compass heading (deg, 0 = north, 0 <= h < 360) every vehicle is
#                            commanded to hold while `fly` streams setpoints; auto (default):
#                            a survey's lane heading, north otherwise. The square camera
#                            footprint of the coverage figures turns with it.
# task:                      exactly one of barrier, sweep, path, survey
#   barrier:
#     polygon: [[x, y, z], ...]  >= 3 distinct vertices of a planar, non-self-intersecting
#                            polygon (convex or not): the static region B (eq. 12)
#   sweep:                   a volume S swept by its cross-section F(t) (eq. 25-27)
#     volume:                union of pieces, each exactly one of
#       - box: {min: [x, y, z], max: [x, y, z]}       min < max on every axis
#       - extrude: {outline: [[u, v], ...], from: 10, to: 60}
#                            a planar outline in the cross-section coordinates of `axis`
#                            (x: (y, z); y: (z, x); z: (x, y)) extruded from..to along it
#     axis: x                sweep direction: x | y | z
#     speed: 1.5             g0 (m/s, > 0); condition 26: must not exceed vehicles.max_speed
#                            (and for bounded laws must stay below the axis gain)
#     start: 10              F(0) = {q in S : q[axis] = start}; start and end lie inside the
#     end: 60                volume's extent along the axis, and every cross-section between
#                            them is non-empty. end < start sweeps backwards.
#   path:                    a planar region translated along waypoints (lawn-mower patterns)
#     polygon: [[x, y, z], ...]  F(0)
#     waypoints: [[x, y, z], ...]  >= 2, no consecutive repeats; F is displaced by
#                            waypoints[k] - waypoints[0] when it reaches waypoint k
#     speed: 1.0             g0 (m/s, > 0), condition 26 as for sweep
#     max_accel: 0.5         m/s^2 (> 0, default 1) at turns
#     field: [[x, y, z], ...]  optional ground polygon the sweep must cover
#   survey:                  a ground field swept by F(t) along planned lanes (examples:
#                            missions/examples/; the planner: README, Field surveys)
#     field: [[lat, lon], ...]   the field ([x, y] m with frame: local), or {polygon: ..}
#                            or {file: f.geojson|.kml|.kmz|.plan, name: .., role: ..}
#     exclusions: [..]       optional zones never flown over (each as field)
#     obstacles:             optional: {at: [lat, lon], height: 8, inflate: 2} or
#                            {polygon: [..], height: 8, inflate: 2}; height m above ground
#                            (> 0), inflate m kept clear round it (default 2). An obstacle
#                            whose top is 3 m or more below the altitude is flown over (no
#                            cost); a taller one, and every exclusion, is a keep-out. A
#                            keep-out inside the field costs a detour on each lane that
#                            crosses it or a split of the field into cells round it, whichever
#                            plan flies faster (the field is split only where that shortens
#                            the plan; `plan` reports the detours); one on the field's edge
#                            splits it.
#     altitude: 12           m above ground (> 0, <= ceiling); or gsd: cm/px with a sensor
#     ground_alt: 488        optional m AMSL of the field (default the origin's altitude)
#     camera: {footprint: 27}  m, or {sensor_width: mm, focal_length: mm, image_width: px}
#     side_overlap: 0.2      0..0.9 (default 0.2); a lane is count x footprint x (1 - it)
#     heading: auto          lane compass heading (deg, 0 <= h < 360) or auto (default): the
#                            gap-free plan of least flight time
#     speed: 1.5             g0 (m/s, > 0, <= vehicles.max_speed)
#     headland: 0            m left out along the field's edge (>= 0, default 0)
#     max_accel: 0.5         m/s^2 (> 0, default 0.5) at turns
#     ceiling: 120           m above ground, the legal limit (default 120)
# end_action: land           land | rtl | hold (default land)
# failures:                  optional simulated failures
#   - {vehicle: 3, kill_at: 21.0}   vehicle = MAVLink system id, 1..count (1-based; vehicle 1
#                            is the first initial position); kill_at in 0..duration s
# world:                     optional: what the built-in simulator's world holds (`fly`
#                            without connections; the coordinator never reads it)
#   links:                   link faults, drawn in simulation time from `seed` (netem's model)
#     - vehicle: 2           system id (omit: every vehicle; a rule for one vehicle wins)
#       direction: both      up (to the vehicle) | down (from it) | both (default)
#       loss: 0.3            share lost independently, 0..1 (or gemodel, not both)
#       gemodel: {p: 0.0278, r: 0.25, loss_bad: 1, loss_good: 0}   bursty loss per packet:
#                            good->bad p, bad->good r (mean burst 1/r packets), loss in each
#       duplicate: 0.05      share sent twice
#       delay: 0.15          s, each packet (0..60); jitter: 0.05 s uniform +- (<= delay)
#       reorder: 0.05        share that skips the delay (needs a delay), as netem's reorder
#       blackholes: [[60, 65]]  mission-time windows [start, end] s in which all is lost
# connections: []            optional MAVLink URLs for `fly` (default: built-in simulator):
#                            udpin://host:port, udpout://host:port, tcpout://host:port,
#                            serial://device:baud (e.g. serial:///dev/ttyUSB0:57600)
# ---------------------------------------------------------------------------------------------
#
# Choices for this case (the paper gives n, K, the start box and the barrier only):
# - gamma = 2: tanh(2 e) > 0.96 for |e| > 1 m, so the speed stays near the eq. 18 bound
#   |K| = sqrt(2.5^2 + 0.5^2 + 0.5^2) = 2.598 m/s until the vehicles reach x = 20 (a kinematic
#   check: 6.8..8.3 s). gamma = 2 also halves the final convergence time of gamma = 1.
# - max_speed = 2.6 m/s: the paper's u_max; the loader checks |K| <= max_speed.
# - sensing_range r_s = 2 m: 20 cells share the 100 m^2 barrier; at the centroidal Voronoi
#   configuration no point of B is farther than about 1.8 m from its vehicle.
#   comm_range r_c = 8 m > r_s reaches every Voronoi neighbour on the barrier.
# - duration = 100 s: the kinematic check reached mean |C_Vi - p_i| < 1 cm after about 57 s
#   (gamma = 1: not within 100 s); `gcs-swarm simulate --paper-model` ends at
#   3.6 mm.
# - seed 7: the same start positions as the other paper cases.
name: case2-barrier-bounded
frame: local
seed: 7
duration: 100
vehicles:
  count: 20
  initial_positions:
    random_box: {min: [0, 0, 0], max: [4, 4, 2]}
  max_speed: 2.6
  sensing_range: 2.0
  comm_range: 8.0
control:
  law: bounded
  gains: [2.5, 0.5, 0.5]
  gamma: 2.0
  rate_hz: 20
task:
  barrier:
    polygon: [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
end_action: land
