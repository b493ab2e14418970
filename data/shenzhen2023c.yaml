name: shenzhen2023c
description: >
  2023 Shenzhen Cup, problem C (translated). An obstacle circle of radius 500 m. Stations A and
  B lie on the extension of one diameter, on opposite sides of the circle: A is 1 km from the
  centre, B 3.5 km. Two drones leave A and B at the same moment, flying at a constant 10 m/s,
  the one from A to B and the one from B to A. They must avoid the circle, and they must never
  "meet": at every moment the line segment joining the two drones must intersect the obstacle
  circle. The turning radius is at least 30 m.
  Q1: make the arrival of whichever drone arrives first as early as possible; give both paths
  and the arrival times. Q2: make the arrival of whichever drone arrives last as early as
  possible. Q3: how do the optimal paths of Q1 and Q2 change as B's distance from the centre
  varies? Q4: as B's speed varies in [10, 30] m/s? Q5: how does the Q2 path change as B's speed
  varies in [10, 50] m/s and B's distance in [1, 10] km?
parameters:
  dB: 3500.0      # distance of station B from the centre [m]
  vB: 10.0        # speed of the drone leaving B [m/s]
world: {dimension: 2, bounds: {min: [-2000, -2000], max: [11000, 2000]}, resolution: 10}
safety: {obstacle_clearance: 0.0, separation: 0.0}
drone_defaults: {motion: fixed_speed, speed: 10.0, min_turn_radius: 30.0,
                 earliest_departure: 0.0, latest_departure: 0.0}
obstacles: [{type: cylinder, center: [0, 0], radius: 500}]
couplings: [{type: line_of_sight_blocked, drones: [A, B], obstacle: 0}]
objective: first_arrival
drones:
  - {id: A, start: [-1000, 0], goal: ["${dB}", 0]}
  - {id: B, start: ["${dB}", 0], goal: [-1000, 0], speed: "${vB}"}
study:
  objectives:
    - {objective: first_arrival, label: Q1}
    - {objective: makespan, label: Q2}
  sweeps:
    - {label: Q3, parameter: dB, values: "1000:10000:500", tolerance: 1}
    - {label: Q4, parameter: vB, values: "10:30:1", tolerance: 0.01}
    - {label: Q5, parameter: [vB, dB], values: ["10:50:5", "1000:10000:1000"], objectives: [Q2]}
settings:
  fidelity: {runs: 6}
report:
  title: "Two fixed-speed drones that must never see each other: the 2023 Shenzhen Cup, problem C"
