# The transport of transport_base with the link down for 2 s in the middle, both
# directions at once (a network cut): nothing sent in [8 s, 10 s) arrives; what
# was in flight at 8 s still does (LinkConfig.outages, see coop_teleop_channel.link).
# command_timeout_s (0.5 s) after the last command the slaves' desired velocity
# falls to zero and they hold the grasp; when the link returns, the master's
# commands and energy arrive again. Checked by `coop-teleop faults` (case a).
extends: transport_base.yaml
scenario: transport_outage
description: transport_base with a 2 s link outage (both directions) from 8 s to 10 s
duration_s: 20.0
channel:
  master_to_slave: {delay_s: 0.05, outages: [[8.0, 10.0]]}
  slave_to_master: {delay_s: 0.05, outages: [[8.0, 10.0]]}
