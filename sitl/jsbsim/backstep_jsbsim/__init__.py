"""backstep-jsbsim: a JSBSim aircraft served as the backstep HIL plant
(docs/jsbsim.md)."""
