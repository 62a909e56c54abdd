"""Robot descriptions for coop_teleop: DH tables from YAML and URDF generated from them (one file for PyBullet and Pinocchio).

Public API (kept stable, other packages depend on it)::

    from coop_teleop_description import DHJoint, LinkInertia, ArmDescription, load_arm, config_dir

ROS-free: numpy and PyYAML only.
"""

from .paths import config_dir
from .arm import DHJoint, LinkInertia, ArmDescription, load_arm, available_arms, rpy_to_matrix, matrix_to_rpy, manipulability
from .tree import RobotTree, load_tree

__all__ = ['DHJoint', 'LinkInertia', 'ArmDescription', 'load_arm', 'config_dir',
           'available_arms', 'rpy_to_matrix', 'matrix_to_rpy', 'manipulability', 'RobotTree', 'load_tree']
