"""The paper's control law, pure (numpy and numba kernels, no ROS imports).

Sakai, Fukushima, Matsuno, *Leader-Follower Navigation in Obstacle Environments While
Preserving Connectivity Without Data Transmission*. One module per equation group, each with
its own compiled kernels (`_jit`) beside the equation numbers:

- `params`: parameters, presets, validation (Theorems 1-3 conditions), the kernels' record.
- `observation`: `LocalObservation`, robot i's body-frame view (Remark 1).
- `geometry`: phi (17) and exact distances.
- `sensing`: E_s, E_n, ray casting and observations, (7)-(12).
- `deactivation`: link deactivation, (16)-(24) with Remark 2.
- `potentials`: direction of the input, (25)-(31).
- `bounds`: magnitude of the input, (36)-(50) and Appendix D.
- `leader`: the leader's direction along its target path.
- `controller`: `compute_input` (one robot) and `group_inputs` (one step of a group).
- `graph`: Laplacian, Fiedler value (54), connectivity and G_sigma.
"""

from .controller import ControlResult, compute_input
from .graph import fiedler_value, is_connected, laplacian, sigma_graph
from .observation import LocalObservation
from .params import (PARAMETER_TABLE, PRESETS, ParameterError, Params, ParamSpec, Violation,
                     check, params_from_mapping, validate)
from .sensing import (Obstacles, neighbor_graph, observe, point_obstacle_distance, ray_cast,
                      segment_obstacle_distance, sensing_graph)

__all__ = [
    "ControlResult", "compute_input", "fiedler_value", "is_connected", "laplacian",
    "sigma_graph", "LocalObservation", "PARAMETER_TABLE", "PRESETS", "ParameterError",
    "Params", "ParamSpec", "Violation", "check", "params_from_mapping", "validate",
    "Obstacles", "neighbor_graph", "observe", "point_obstacle_distance", "ray_cast",
    "segment_obstacle_distance", "sensing_graph",
]
