"""gcs_swarm.geometry: regions, bounded Voronoi partitions and centroids (pure maths).

`warm_up()` compiles or loads the numba small-swarm kernel; call it before a control loop.
"""

from gcs_swarm.geometry.jit import warm_up

__all__ = ["warm_up"]
