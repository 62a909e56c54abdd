"""Topic names, QoS profiles, the energy-packet codec and numpy/message conversions for coop_teleop."""
