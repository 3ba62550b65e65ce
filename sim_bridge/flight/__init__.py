"""sim_bridge.flight"""
