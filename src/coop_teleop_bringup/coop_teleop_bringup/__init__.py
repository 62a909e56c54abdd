"""Scenario runner, recorder, plots and launch files for coop_teleop."""
