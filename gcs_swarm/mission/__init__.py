"""gcs_swarm.mission"""
