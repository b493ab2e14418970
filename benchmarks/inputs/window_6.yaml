name: window_6
description: >
  Six drones cross a wall through one window 24 m wide and 20 m tall, three each way: every
  path funnels through the opening, so the drones take turns in it. The case on which the
  minimum-snap ablation found no plan (issue 32).
world:
  bounds: {min: [0, 0, 0], max: [300, 200, 60]}
  resolution: 4.0
safety:
  obstacle_clearance: 2.0
  separation: 6.0
drone_defaults:
  v_max: 10.0
  a_max: 4.0
obstacles:
  # the wall x in [148, 152], the window y in [88, 112], z in [20, 40]
  - {type: box, min: [148, 0, 0], max: [152, 88, 60]}
  - {type: box, min: [148, 112, 0], max: [152, 200, 60]}
  - {type: box, min: [148, 88, 0], max: [152, 112, 20]}
  - {type: box, min: [148, 88, 40], max: [152, 112, 60]}
drones:
  - {id: W0, start: [20, 40, 10], goal: [280, 160, 50]}
  - {id: W1, start: [20, 100, 30], goal: [280, 100, 30]}
  - {id: W2, start: [20, 160, 50], goal: [280, 40, 10]}
  - {id: W3, start: [280, 60, 30], goal: [20, 140, 30]}
  - {id: W4, start: [280, 100, 15], goal: [20, 100, 45]}
  - {id: W5, start: [280, 140, 30], goal: [20, 60, 30]}
