name: plane
description: >
  A 2D case (world.dimension 2: every point is [x, y]): four drones cross a field of round and
  rectangular obstacles in the plane, as in contest problems stated on a map. Exercises the
  8-connected grid, circles (sphere and cylinder are the same in 2D) and planar boxes.
world:
  dimension: 2
  bounds: {min: [0, 0], max: [1000, 600]}
  resolution: 5.0
safety:
  obstacle_clearance: 10.0
  separation: 25.0
drone_defaults:
  v_max: 15.0
  a_max: 5.0
obstacles:
  - {type: cylinder, center: [300, 300], radius: 60}
  - {type: sphere, center: [650, 200], radius: 50}
  - {type: box, min: [450, 350], max: [560, 600]}
  - {type: box, min: [150, 0], max: [210, 180]}
  - {type: cylinder, center: [800, 420], radius: 40}
drones:
  - {id: P1, start: [20, 300], goal: [980, 300]}
  - {id: P2, start: [980, 550], goal: [20, 100]}
  - {id: P3, start: [500, 20], goal: [520, 320]}
  - {id: P4, start: [20, 560], goal: [960, 40], earliest_departure: 5.0}
