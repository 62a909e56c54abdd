"""Robot descriptions for coop_teleop: DH tables from YAML and URDF generated from them (one file for PyBullet and Pinocchio)."""
