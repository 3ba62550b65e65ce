"""gcs_swarm.coordinator: the mission phase machine, the control tick and the safety layer
(pure logic over vehicle proxies and an explicit ``now_s``; the asyncio app wires it)."""
