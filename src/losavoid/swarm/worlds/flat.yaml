name: flat
description: an ASPIRE-like flat (12 m x 8 m, four rooms off a hallway, 1 m doorways, furniture, two slow residents); six robots, each to a goal in another room through the doorways
duration: 150
dt: 0.05
robots:
  radius: 0.2
  speed: 0.4
  pattern:
    kind: list
    robots:
      - {start: {x: 1.0, y: 0.8, heading: 1.57}, waypoints: [[3.0, 2.5], [3.0, 4.0], [9.0, 4.0], [9.0, 5.5]], goal: [8.0, 7.0]}
      - {start: {x: 11.0, y: 7.4, heading: -1.57}, waypoints: [[9.0, 5.5], [9.0, 4.0], [3.0, 4.0], [3.0, 2.5]], goal: [0.8, 2.5]}
      - {start: {x: 11.0, y: 1.0, heading: 3.14}, waypoints: [[9.0, 2.5], [9.0, 4.0], [3.0, 4.0], [3.0, 5.5]], goal: [4.5, 7.0]}
      - {start: {x: 4.5, y: 7.4, heading: 3.14}, waypoints: [[3.0, 5.5], [3.0, 4.0], [9.0, 4.0], [9.0, 2.5]], goal: [8.0, 1.0]}
      - {start: {x: 4.5, y: 1.0, heading: 3.14}, waypoints: [[3.0, 2.5], [3.0, 4.0], [9.0, 4.0], [9.0, 2.5]], goal: [11.2, 2.0]}
      - {start: {x: 0.6, y: 4.0, heading: 0.0}, goal: [11.4, 4.0]}
obstacles:
  # furniture: a table, a cupboard, a sofa, a bed, a plant in the hallway
  - {start: {x: 1.5, y: 1.5}, radius: 0.4}
  - {start: {x: 10.0, y: 1.0}, radius: 0.5}
  - {start: {x: 1.5, y: 6.8}, radius: 0.4}
  - {start: {x: 10.6, y: 6.2}, radius: 0.6}
  - {start: {x: 6.0, y: 4.6}, radius: 0.25}
  # residents: slow walkers (0.3 m/s) between rooms
  - {start: {x: 11.0, y: 3.8}, radius: 0.25, kind: waypoints, speed: 0.3, waypoints: [[1.0, 3.8]]}
  - {start: {x: 9.0, y: 1.8}, radius: 0.25, kind: waypoints, speed: 0.3, waypoints: [[9.0, 4.2], [3.0, 4.2], [3.0, 6.0]]}
walls:
  # outer walls
  - [0.0, 0.0, 12.0, 0.0]
  - [12.0, 0.0, 12.0, 8.0]
  - [12.0, 8.0, 0.0, 8.0]
  - [0.0, 8.0, 0.0, 0.0]
  # the hallway's two walls, a 1 m doorway into each room
  - [0.0, 3.0, 2.5, 3.0]
  - [3.5, 3.0, 8.5, 3.0]
  - [9.5, 3.0, 12.0, 3.0]
  - [0.0, 5.0, 2.5, 5.0]
  - [3.5, 5.0, 8.5, 5.0]
  - [9.5, 5.0, 12.0, 5.0]
  # between the rooms
  - [6.0, 0.0, 6.0, 3.0]
  - [6.0, 5.0, 6.0, 8.0]
