//! The autopilot loop: sensors -> controller -> actuators; modes, failsafes.
