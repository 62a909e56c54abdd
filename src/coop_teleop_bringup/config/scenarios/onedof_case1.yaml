# Thesis 4.1.3 case 1: delay 0.0 s each way, tanks off.
extends: onedof_base.yaml
scenario: onedof_case1
description: "4.1.3 case 1: delay 0.0 s, tanks off"
channel:
  master_to_slave: {delay_s: 0.0}
  slave_to_master: {delay_s: 0.0}
tanks:
  enabled: false
