"""gcs_swarm.mavlink"""
