"""Test-wide set-up: each pytest process talks DDS on its own domain, on localhost only."""

import os

os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
