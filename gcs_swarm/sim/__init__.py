"""gcs_swarm.sim"""
