# 50 robots at scale (issue #16): a random group of 50 (Sec. VI parameters, T = 0.5 s) follows
# the leader along a straight 30 m path in open space until the whole group is past 0.5 m. The
# batch simulator finishes it in 3,243 periods, 0 violations
# (python -m lf_sim.experiment run --world worlds/swarm50.yaml --out DIR); the ROS stack runs
# it with scripts/spawn_robots.sh 50 --world worlds/swarm50.yaml --lockstep --cmd-vel-timeout
# 0.1, which puts the 50 controllers in several processes (docs/ROS_STACK.md "Several robots per
# process"; the 0.1 s watchdog as in scripts/demo.sh, else each period covers less of a step).
name: swarm50
params: experiment
robots: {generate: {count: 50, seed: 1}}
path: [[0.0, 0.0], [30.0, 0.0]]
finish: {arc_length: 0.5}
max_steps: 12000
sensing: {n_rays: 360, circles: false}
