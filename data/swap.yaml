name: swap
description: >
  Six drones evenly spaced on a circle of radius 250 m each fly to the opposite point at the same
  height, around a central pillar: every path crosses every other near the pillar, the hardest
  case for deconfliction per drone. Exercises many conflict boxes between all pairs.
world:
  bounds: {min: [0, 0, 0], max: [600, 600, 80]}
  resolution: 5.0
safety:
  obstacle_clearance: 5.0
  separation: 15.0
drone_defaults:
  v_max: 12.0
  a_max: 4.0
obstacles:
  - {type: cylinder, center: [300, 300], radius: 30}
drones:
  - {id: S0, start: [550.0, 300.0, 40], goal: [50.0, 300.0, 40]}
  - {id: S1, start: [425.0, 516.5, 40], goal: [175.0, 83.5, 40]}
  - {id: S2, start: [175.0, 516.5, 40], goal: [425.0, 83.5, 40]}
  - {id: S3, start: [50.0, 300.0, 40], goal: [550.0, 300.0, 40]}
  - {id: S4, start: [175.0, 83.5, 40], goal: [425.0, 516.5, 40]}
  - {id: S5, start: [425.0, 83.5, 40], goal: [175.0, 516.5, 40]}
