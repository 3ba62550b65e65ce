# expect: world.links[0].jitter: 0.2 s is more than the delay 0.1 s (a packet cannot arrive before it is sent)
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
  barrier:
    polygon: [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]
world:
  links:
    - {delay: 0.1, jitter: 0.2}  # <-
