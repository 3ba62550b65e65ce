"""gcs-swarm: a ground-control swarm coordinator flying Voronoi coverage over MAVLink."""

__version__ = "0.1.0"
