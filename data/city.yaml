name: city
description: >
  Eight drones cross a small downtown of blocks of mixed heights and three round towers. Some
  blocks are low enough to fly over and some are not, so the paths climb, descend and thread
  between buildings; several pairs cross in the streets. This is the default dataset of
  `make report`.
world:
  bounds: {min: [0, 0, 0], max: [600, 600, 120]}
  resolution: 5.0
safety:
  obstacle_clearance: 8.0
  separation: 15.0
drone_defaults:
  v_max: 12.0
  a_max: 4.0
obstacles:
  - {type: box, min: [100, 100, 0], max: [180, 170, 95]}
  - {type: box, min: [230, 90, 0], max: [290, 160, 40]}
  - {type: box, min: [340, 100, 0], max: [420, 180, 110]}
  - {type: box, min: [460, 80, 0], max: [520, 150, 60]}
  - {type: box, min: [90, 240, 0], max: [160, 330, 50]}
  - {type: box, min: [220, 230, 0], max: [300, 300, 120]}
  - {type: box, min: [350, 240, 0], max: [430, 320, 70]}
  - {type: box, min: [100, 400, 0], max: [190, 470, 105]}
  - {type: box, min: [250, 390, 0], max: [330, 480, 35]}
  - {type: box, min: [380, 400, 0], max: [450, 500, 90]}
  - {type: cylinder, center: [200, 200], radius: 14, z_min: 0, z_max: 120}
  - {type: cylinder, center: [480, 260], radius: 18, z_min: 0, z_max: 120}
  - {type: cylinder, center: [330, 350], radius: 12, z_min: 0, z_max: 80}
drones:
  - {id: D0, start: [30, 30, 30], goal: [570, 570, 50]}
  - {id: D1, start: [570, 30, 40], goal: [30, 570, 30]}
  - {id: D2, start: [30, 300, 60], goal: [570, 320, 60]}
  - {id: D3, start: [300, 30, 50], goal: [310, 570, 45]}
  - {id: D4, start: [570, 560, 80], goal: [40, 60, 70], v_max: 15.0}
  - {id: D5, start: [30, 560, 40], goal: [560, 200, 30]}
  - {id: D6, start: [200, 570, 25], goal: [450, 30, 25], v_max: 10.0}
  - {id: D7, start: [570, 420, 55], goal: [60, 160, 45], a_max: 3.0}
