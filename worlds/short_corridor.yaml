# A small, fast world for tests and demos: 3 robots (Sec. V parameters) go through a straight
# 0.6 m wide, 1.5 m long corridor made of two polygons (virtual walls). Runs in ~1 s in the
# batch simulator.
name: short_corridor
params: simulation
robots:
  - {name: robot_1, x: -0.6, y: 0.1, yaw: 0.5}
  - {name: robot_2, x: -1.2, y: -0.1, yaw: -2.0}
  - {name: robot_3, x: 0.0, y: 0.0, yaw: 0.0}
leader: robot_3
path: [[0.0, 0.0], [8.0, 0.0]]  # runs on past the finish: the group trails the leader by ~2 d_r
obstacles:
  polygons:
    - [[0.5, 0.3], [2.0, 0.3], [2.0, 0.8], [0.5, 0.8]]
    - [[0.5, -0.3], [2.0, -0.3], [2.0, -0.8], [0.5, -0.8]]
  spacing: 0.05
finish: {arc_length: 2.6}
max_steps: 3000
sensing: {n_rays: 360, circles: false}
