name: paper_1
description: 'Doorway: a narrow gap in a wall of boxes; the pair enters and leaves it at right angles'
room: [0.0, 0.0, 3.5, 3.5]
start: {x: 1.0, y: 0.85, theta: 0.0}
goal: {x: 2.5, y: 2.65, theta: 0.0}
obstacles:
- {type: box, x: 0.71, y: 1.75, size_x: 1.42, size_y: 0.3, height: 0.55, yaw: 0.0}
- {type: box, x: 2.79, y: 1.75, size_x: 1.42, size_y: 0.3, height: 0.55, yaw: 0.0}
- {type: box, x: 1.75, y: 0.35, size_x: 0.4, size_y: 0.4, height: 0.3, yaw: 0.0}
- {type: box, x: 1.75, y: 3.15, size_x: 0.4, size_y: 0.4, height: 0.3, yaw: 0.0}
