name: straight
description: 'A short straight carry in an empty room: the end-to-end smoke test and the sync benchmark walk'
room: [0.0, 0.0, 4.0, 3.0]
start: {x: 1.2, y: 1.5, theta: 0.0}
goal: {x: 2.2, y: 1.5, theta: 0.0}
obstacles:
- {type: box, x: 3.7, y: 0.4, size_x: 0.3, size_y: 0.3, height: 0.4}
