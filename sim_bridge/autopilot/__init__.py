"""sim_bridge.autopilot"""
