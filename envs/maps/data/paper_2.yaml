name: paper_2
description: 'Corner: an L-shaped passage around a large block; the pair turns 90 deg in it'
room: [0.0, 0.0, 3.0, 3.0]
start: {x: 0.9, y: 0.44, theta: 0.0}
goal: {x: 2.56, y: 2.0, theta: 1.5707963267948966}
obstacles:
- {type: box, x: 1.07, y: 1.93, size_x: 2.14, size_y: 2.14, height: 0.5, yaw: 0.0}
- {type: box, x: 2.8, y: 0.2, size_x: 0.4, size_y: 0.4, height: 0.4, yaw: 0.0}
