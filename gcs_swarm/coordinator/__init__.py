"""gcs_swarm.coordinator: the mission phase machine and the control tick (pure logic over
vehicle proxies and an explicit ``now_s``; the asyncio app wires it). The safety layer every
command passes through is `gcs_swarm.safety`, shared with the kinematic simulation."""
