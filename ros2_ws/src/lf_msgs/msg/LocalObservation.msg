# What robot i senses at one instant, and nothing else (the paper's sensing model and Remark 1).
# Everything is in robot i's body frame: origin at x_i, x axis forward. There are no robot
# identities (a follower cannot tell the leader from another robot) and no world coordinates.

# stamp: when the poses behind this observation were measured.
# frame_id: the observing robot's body frame, "<robot>/base_link".
std_msgs/Header header

# Relative positions x_ji = x_j - x_i of the robots j in S_i, the robots within d_s whose line of
# sight keeps clearance d_l from every obstacle, (7) and (8). [m; body frame of robot i]
# robot_x and robot_y have the same length.
float64[] robot_x
float64[] robot_y

# Detected obstacle points O_i, (9) and (10): the first hit of each sensor ray within d_s.
# [m; body frame of robot i]; obstacle_x and obstacle_y have the same length.
float64[] obstacle_x
float64[] obstacle_y

# Optional circle approximation of the detected obstacles (Appendix D of the paper): centres and
# radii of the circles that at least one ray hit. Empty unless the sensor runs in circle mode.
# [m; body frame of robot i]; the three arrays have the same length.
float64[] circle_x
float64[] circle_y
float64[] circle_r
