"""gcs_swarm.geometry"""
