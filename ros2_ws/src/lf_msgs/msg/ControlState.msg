# What one controller decided at one control period, published for analysis and visualization.

# stamp: the stamp of the observation the input was computed from.
# frame_id: the robot's body frame at that instant, "<robot>/base_link".
std_msgs/Header header

# u_i, the displacement planned for this period, (50). [m; body frame at plan time]
geometry_msgs/Vector3 u
# v_i, the direction vector: (25) for a follower, from the target path for the leader.
geometry_msgs/Vector3 v

# The magnitude bounds of (49), +inf where a bound does not apply. [m]
float64 u_bar
float64 u_bar_con1
float64 u_bar_con2
float64 u_bar_col
float64 u_bar_obs
float64 u_bar_los

# The neighbours N_i (12) as relative positions [m; body frame at plan time], and for each of
# them whether the link is preserved (sigma_ij = 1, (24)). Same length.
float64[] neighbor_x
float64[] neighbor_y
bool[] preserved

# The latency budget (free-running; docs/CONTROLLER.md "The latency budget"). driven: false when
# this period's plan was not driven because its inputs were too old for the budget (the robot
# held still). response: sim time from the publication of the plan's odometry or observation,
# whichever is older, to the plan's first command [s; sim time; 0 in lockstep]. held_periods,
# late_commands: this controller's totals so far, plans over the budget (held when
# enforce_response_budget) and mid-drive commands over it (replaced by a stop when enforced).
# A plan's control_state is sent again, same stamp, when late_commands changes.
bool driven
float64 response
uint32 held_periods
uint32 late_commands
