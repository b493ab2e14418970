name: sanity
description: >
  Two drones cross over a square in front of one pillar and one block; a third flies a parallel
  track. Small enough to check by hand: each stage runs in well under a second, and the two
  crossing drones produce exactly one conflict box.
world:
  bounds: {min: [0, 0, 0], max: [200, 200, 60]}
  resolution: 5.0
safety:
  obstacle_clearance: 5.0
  separation: 10.0
drone_defaults:
  v_max: 10.0
  a_max: 4.0
obstacles:
  - {type: cylinder, center: [100, 100], radius: 15, z_min: 0, z_max: 60}
  - {type: box, min: [40, 140, 0], max: [70, 170, 40]}
drones:
  - {id: A, start: [20, 100, 30], goal: [180, 100, 30]}
  - {id: B, start: [100, 20, 30], goal: [100, 180, 30]}
  - {id: C, start: [20, 45, 30], goal: [180, 45, 30], v_max: 8.0}
