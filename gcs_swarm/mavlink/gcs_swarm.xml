<?xml version="1.0"?>
<!-- gcs-swarm's MAVLink dialect: common.xml plus the lockstep handshake between a ground
     station and a simulator (the way PX4 SITL steps its simulator, over MAVLink).
     Generated into Python with pymavlink's mavgen on first use (gcs_swarm/mavlink/dialect.py).
     Ids from the unallocated range of all.xml (52100 .. 59999). -->
<mavlink>
  <include>common.xml</include>
  <dialect>52</dialect>
  <messages>
    <message id="52500" name="SIM_LOCKSTEP_GRANT">
      <description>Ground station to a lockstep simulator, once per control tick and per simulated vehicle, after that tick's commands to the vehicle: the simulator may advance its world up to grant_usec (never past it). Sent after every message of the tick on the same path, so a simulator that receives it has every command the vehicle must act on before then.</description>
      <field type="uint8_t" name="target_system">Simulated vehicle the grant is sent to</field>
      <field type="uint8_t" name="target_component">Component (MAV_COMP_ID_AUTOPILOT1)</field>
      <field type="uint64_t" name="grant_usec" units="us">Simulation time (since the simulator started) the world may advance to</field>
    </message>
    <message id="52501" name="SIM_LOCKSTEP_STATUS">
      <description>Lockstep simulator to the ground station, per simulated vehicle and on that vehicle's own path, once it has stepped as far as its grant allows (and again, unchanged, while it waits): every message that vehicle emitted up to time_usec was sent before this one.</description>
      <field type="uint64_t" name="time_usec" units="us">Simulation time reached (since the simulator started)</field>
      <field type="uint64_t" name="grant_usec" units="us">The grant it stepped to (0 before the first grant)</field>
    </message>
  </messages>
</mavlink>
