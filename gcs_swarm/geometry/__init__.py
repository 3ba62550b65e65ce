"""gcs_swarm.geometry: regions, bounded Voronoi partitions and centroids (pure maths).

`warm_up()` compiles or loads the numba partition kernels (see `jit`); call it before a
control loop.
"""

from gcs_swarm.geometry.jit import warm_up

__all__ = ["warm_up"]
