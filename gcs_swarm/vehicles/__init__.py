"""gcs_swarm.vehicles: the per-vehicle layer, sans-IO (decoded messages and ``now_s`` in,
messages out): frames, state proxy, command sender, parameter reads, setpoint builders and
per-autopilot strategies. No sockets, no clocks, no asyncio here."""
