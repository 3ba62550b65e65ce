"""gcs_swarm.coverage"""
