name: paper_4
description: 'Clutter: eight boxes scattered across the room; the pair weaves between them'
room: [0.0, 0.0, 3.5, 3.5]
start: {x: 0.75, y: 0.7, theta: 1.5707963267948966}
goal: {x: 2.6, y: 2.1, theta: 1.5707963267948966}
obstacles:
- {type: box, x: 1.55, y: 0.45, size_x: 0.42, size_y: 0.42, height: 0.5, yaw: 0.0}
- {type: box, x: 1.2, y: 1.55, size_x: 0.42, size_y: 0.42, height: 0.4, yaw: 0.3}
- {type: box, x: 2.3, y: 1.2, size_x: 0.42, size_y: 0.336, height: 0.35, yaw: 0.0}
- {type: box, x: 2.0, y: 2.45, size_x: 0.378, size_y: 0.378, height: 0.45, yaw: 0.785}
- {type: box, x: 3.1, y: 2.0, size_x: 0.42, size_y: 0.42, height: 0.6, yaw: 0.0}
- {type: box, x: 0.55, y: 2.65, size_x: 0.42, size_y: 0.42, height: 0.3, yaw: 0.0}
- {type: box, x: 1.35, y: 3.15, size_x: 0.42, size_y: 0.336, height: 0.4, yaw: 0.0}
- {type: box, x: 3.05, y: 0.45, size_x: 0.42, size_y: 0.42, height: 0.5, yaw: 0.4}
