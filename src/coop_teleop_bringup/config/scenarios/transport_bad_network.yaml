# The transport of transport_base over a bad network, both directions:
# * bursty loss, Gilbert-Elliott with loss_good = 0, loss_bad = 1: the long-run
#   loss rate is p_good_to_bad / (p_good_to_bad + p_bad_to_good)
#   = 0.0125 / (0.0125 + 0.05) = 0.20, in bursts of geometric length with mean
#   1 / p_bad_to_good = 20 packets (the chain steps once per packet; master->slave
#   carries ~3.1 packets per 1 ms tick, so a mean burst is ~6 ms of every stream);
# * 10 % of the packets duplicated (the tank ports must reject the copies);
# * variable delay uniform in [20 ms, 200 ms], reordering allowed.
# Checked by `coop-teleop faults` (case b).
extends: transport_base.yaml
scenario: transport_bad_network
description: transport_base over 20 % bursty loss, 10 % duplication, 20-200 ms reordering delay
duration_s: 30.0
channel:
  master_to_slave: &bad
    delay_s: 0.02
    delay_max_s: 0.2
    reorder: true
    duplicate_p: 0.1
    loss_model: gilbert_elliott
    p_good_to_bad: 0.0125
    p_bad_to_good: 0.05
    loss_good: 0.0
    loss_bad: 1.0
  slave_to_master: *bad
