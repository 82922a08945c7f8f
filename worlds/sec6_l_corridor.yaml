# The Sec. VI experiment rebuilt: 7 robots (leader robot_7 in front, as in Fig. 11), the
# experiment parameters of Sec. VI, and an L-shaped corridor of virtual obstacles: 1.2 m wide
# (2 d_o = 0.6 m), a 4.6 m leg along +x, a 90 deg left turn, a 4.5 m leg along +y. Walls are
# 0.1 m thick polygons; a back wall closes the start. The finish (arc length 7.5 m) is 3.5 m
# past the turn, so every robot has gone round the corner.
name: sec6_l_corridor
params: experiment
robots:
  - {name: robot_1, x: -0.45, y: 0.22, yaw: 0.0}
  - {name: robot_2, x: -0.45, y: -0.22, yaw: 0.0}
  - {name: robot_3, x: -0.95, y: 0.0, yaw: 0.0}
  - {name: robot_4, x: -1.45, y: 0.22, yaw: 0.0}
  - {name: robot_5, x: -1.45, y: -0.22, yaw: 0.0}
  - {name: robot_6, x: -1.95, y: 0.0, yaw: 0.0}
  - {name: robot_7, x: 0.0, y: 0.0, yaw: 0.0}
leader: robot_7
path: [[0.0, 0.0], [4.0, 0.0], [4.0, 9.0]]
obstacles:
  polygons:
    # outer wall: along y = -0.6, then up x = 4.6
    - [[-2.6, -0.7], [4.7, -0.7], [4.7, 4.5], [4.6, 4.5], [4.6, -0.6], [-2.6, -0.6]]
    # inner wall: along y = +0.6, then up x = 3.4
    - [[-2.6, 0.6], [3.4, 0.6], [3.4, 4.5], [3.3, 4.5], [3.3, 0.7], [-2.6, 0.7]]
    # back wall
    - [[-2.7, -0.7], [-2.6, -0.7], [-2.6, 0.7], [-2.7, 0.7]]
  spacing: 0.05
finish: {arc_length: 7.5}
max_steps: 8000
sensing: {n_rays: 360, circles: false}
