name: paper_3
description: 'Chicane: two staggered boxes from opposite walls force an S-turn'
room: [0.0, 0.0, 3.6, 2.5]
start: {x: 0.8, y: 1.9, theta: 0.0}
goal: {x: 2.8, y: 0.6, theta: 0.0}
obstacles:
- {type: box, x: 1.32, y: 0.7, size_x: 0.3, size_y: 1.4, height: 0.45, yaw: 0.0}
- {type: box, x: 2.28, y: 1.8, size_x: 0.3, size_y: 1.4, height: 0.45, yaw: 0.0}
