name: turn
description: 'The pair turns the table by 90 degrees in place (rotations about the table centre)'
room: [0.0, 0.0, 3.5, 3.5]
start: {x: 1.75, y: 1.75, theta: 0.0}
goal: {x: 1.75, y: 1.75, theta: 1.5708}
obstacles: []
