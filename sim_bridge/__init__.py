"""sim_bridge: a MAVLink PX4-SITL stand-in for N quadrotors (physics, autopilot, endpoints)."""
