name: detour
description: 'A 2 m carry; at t = 4 s a box moves onto the straight path: the pair must see it and replan around it'
room: [0.0, 0.0, 4.8, 3.2]
start: {x: 1.0, y: 1.1, theta: 0.0}
goal: {x: 3.5, y: 1.1, theta: 0.0}
obstacles:
- {type: box, x: 2.3, y: 2.85, size_x: 0.3, size_y: 0.3, height: 0.45}
moving:
- {index: 0, time_s: 4.0, pose: {x: 2.3, y: 1.1, theta: 0.0}}
