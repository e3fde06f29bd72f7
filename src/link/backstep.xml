<?xml version="1.0"?>
<!--
  The backstep project dialect: the two messages and the mission command that standard MAVLink lacks.

  It includes nothing on purpose: the standard messages come from the `mavlink`
  crate's built-in ardupilotmega dialect (Rust) or pymavlink's ardupilotmega.xml
  (Python), and frames are dispatched by message id. The ids sit in 42900..42999,
  which ardupilotmega.xml and its includes leave free; tests/gcs/test_dialect.py
  proves it by generating pymavlink bindings for this file together with
  pymavlink's ardupilotmega.xml (mavgen rejects duplicate ids).

  Angles are radians, rates rad/s, angular accelerations rad/s^2 (stability axes).
-->
<mavlink>
  <version>3</version>
  <dialect>42</dialect>
  <enums>
    <enum name="MAV_CMD">
      <description>Commands of the backstep dialect (ids in 42900..42999, which ardupilotmega.xml and its includes leave free).</description>
      <entry value="42900" name="BACKSTEP_CMD_SEGMENT" hasLocation="false" isDestination="false">
        <description>One segment of a maneuver timeline, as a mission item (MAV_FRAME_MISSION). Mode AUTO (custom_mode 3) flies the mission's segments on the mission clock, which starts at 0 when AUTO is entered; when the last segment has ended the vehicle returns to AERO holding the last references. Segments on one signal may not overlap, and items are ordered by start time. Angles are in degrees and rates in degrees per second, as in the maneuver scripts.</description>
        <param index="1" label="Signal" minValue="0" maxValue="2" increment="1">Signal: 0 alpha_ref, 1 beta_ref, 2 p_s_ref.</param>
        <param index="2" label="Shape" minValue="0" maxValue="4" increment="1">Shape: 0 step, 1 ramp, 2 smooth step (quintic), 3 doublet, 4 hold.</param>
        <param index="3" label="Start" units="s" minValue="0">Start time, seconds from the mission start.</param>
        <param index="4" label="Value">Step, ramp, smooth step: the target (deg or deg/s; see param5). Doublet: the amplitude. Hold: unused (0 or NaN).</param>
        <param index="5" label="Relative" minValue="0" maxValue="1" increment="1">0: param4 is an absolute target; 1: param4 is a change from the value at the segment start (the maneuver scripts' `by`). Doublet and hold: 0.</param>
        <param index="6" reserved="true" default="0"/>
        <param index="7" label="Duration" units="s" minValue="0">Duration (s): 0 for a step, greater than 0 for every other shape.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="42900" name="BACKSTEP_SETPOINT">
      <description>Inner-loop setpoint for the AERO mode: angle of attack, sideslip and stability-axis roll rate. Fields whose bit is set in type_mask are ignored (the previous value is kept). A stream of these must keep arriving faster than FS_SP_TIMEOUT or the vehicle enters FAILSAFE.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender time (informational).</field>
      <field type="float" name="alpha_ref" units="rad">Angle of attack reference.</field>
      <field type="float" name="beta_ref" units="rad">Sideslip reference.</field>
      <field type="float" name="p_s_ref" units="rad/s">Stability-axis roll rate reference.</field>
      <field type="uint8_t" name="target_system">System ID (0 = any).</field>
      <field type="uint8_t" name="target_component">Component ID (0 = any).</field>
      <field type="uint8_t" name="type_mask">Bit 0: ignore alpha_ref, bit 1: ignore beta_ref, bit 2: ignore p_s_ref.</field>
    </message>
    <message id="42901" name="BACKSTEP_CONTROLLER_STATE">
      <description>State of the observer-backstepping controller at one control step: measurements, observer estimates, filtered references, backstepping errors, commanded stability-axis angular accelerations and effector commands.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulated time of the control step.</field>
      <field type="float" name="alpha" units="rad">Measured angle of attack.</field>
      <field type="float" name="alpha_hat" units="rad">Observer estimate of alpha.</field>
      <field type="float" name="q_s_hat" units="rad/s">Observer estimate of the stability-axis pitch rate.</field>
      <field type="float" name="beta" units="rad">Measured sideslip.</field>
      <field type="float" name="beta_hat" units="rad">Observer estimate of beta.</field>
      <field type="float" name="r_s_hat" units="rad/s">Observer estimate of the stability-axis yaw rate.</field>
      <field type="float" name="p_s" units="rad/s">Measured stability-axis roll rate.</field>
      <field type="float" name="alpha_ref" units="rad">Filtered alpha reference r.</field>
      <field type="float" name="beta_ref" units="rad">Filtered beta reference r.</field>
      <field type="float" name="p_s_ref" units="rad/s">Roll-rate reference.</field>
      <field type="float" name="z1_alpha" units="rad">Backstepping error z1 of the alpha channel.</field>
      <field type="float" name="z2_alpha">Backstepping error z2 of the alpha channel.</field>
      <field type="float" name="z1_beta" units="rad">Backstepping error z1 of the beta channel.</field>
      <field type="float" name="z2_beta">Backstepping error z2 of the beta channel.</field>
      <field type="float" name="u1" units="rad/s/s">Commanded stability-axis roll acceleration.</field>
      <field type="float" name="u2" units="rad/s/s">Commanded stability-axis pitch acceleration.</field>
      <field type="float" name="u3" units="rad/s/s">Commanded stability-axis yaw acceleration.</field>
      <field type="float" name="elevator">Elevator command, normalised -1..1.</field>
      <field type="float" name="aileron">Aileron command, normalised -1..1.</field>
      <field type="float" name="rudder">Rudder command, normalised -1..1.</field>
      <field type="float" name="throttle">Throttle command 0..1.</field>
      <field type="uint8_t" name="mode">Custom mode: 0 MANUAL, 1 AERO, 2 FAILSAFE, 3 AUTO.</field>
      <field type="uint8_t" name="status">0 ok, 1 controller held its last good output.</field>
      <extensions/>
      <field type="uint8_t" name="law">Law the healthy sensors allow (docs/faults.md): 0 NORMAL (vanes), 1 ALTERNATE (synthesised air data), 2 DIRECT (gyros and attitude only); also the second byte of HEARTBEAT.custom_mode.</field>
    </message>
  </messages>
</mavlink>
