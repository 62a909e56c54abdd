"""Adaptive cooperative slave control (thesis ch. 3), arm controller node and shared slave tank node."""
