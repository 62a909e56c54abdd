"""Passivity layer (energy tanks, SETP, level controller, saturation) and link models with a relay node."""
