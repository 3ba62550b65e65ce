"""gcs_swarm.output"""
