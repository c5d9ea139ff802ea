name: paper_5
description: 'Dynamic: two routes around a central block; at t = 30 s a box moves into the upper one'
room: [0.0, 0.0, 3.5, 3.5]
start: {x: 0.7, y: 1.75, theta: 1.5707963267948966}
goal: {x: 2.8, y: 1.75, theta: 1.5707963267948966}
obstacles:
- {type: box, x: 1.75, y: 1.6, size_x: 0.9, size_y: 1.4, height: 0.5, yaw: 0.0}
- {type: box, x: 1.75, y: 3.25, size_x: 0.5, size_y: 0.5, height: 0.4, yaw: 0.0}
- {type: box, x: 0.25, y: 0.25, size_x: 0.5, size_y: 0.5, height: 0.3, yaw: 0.0}
moving:
- index: 1
  time_s: 30.0
  pose: {x: 1.75, y: 2.75, theta: 0.0}
