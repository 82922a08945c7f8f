"""Pure model of the batch simulator: world files, the Fig. 6 generator, the simulator,
metrics and the stuck rule. Imports numpy, scipy, PyYAML, the standard library and
``lf_nav.core`` only (never rclpy)."""
