"""The mixed society of cockroaches and InsBots (thesis ch. 2): parameters, sensors,
the batched simulator and the top view; ``env.society_v0`` wraps one trial as a
PettingZoo env."""
