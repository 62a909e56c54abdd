"""The hardware side of coop_teleop: the Robot Raconteur bridge to position-controlled arms
(thesis appendix D.2) and a loopback test robot that stands in for them."""
