"""Record, replay and analyze rosbag2 MCAP bags as plain functions (see docs/BAGS.md).

* :mod:`~lf_sim.bag.writer`: rosbag2 directory writer (metadata.yaml v9 + MCAP, ros2 profile);
* :mod:`~lf_sim.bag.msgdefs`: full ``ros2msg`` definitions and RIHS01 hashes from the install;
* :mod:`~lf_sim.bag.reader`: topics, raw and decoded messages from the files alone;
* :mod:`~lf_sim.bag.run_record`: the run's world and parameters stored in the bag;
* :mod:`~lf_sim.bag.recover`: ``python -m lf_sim.bag.recover BAG`` after a SIGKILL;
* :mod:`~lf_sim.bag.replay`: the replay schedule (bag in, (time, topic, bytes) out);
* :mod:`~lf_sim.bag.analysis`: ground truth -> grid -> ``lf_sim.model.metrics`` + figures.

The ROS nodes are in :mod:`lf_sim.nodes` (recorder, replay, analyze).
"""
