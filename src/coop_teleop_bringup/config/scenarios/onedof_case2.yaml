# Thesis 4.1.3 case 2: delay 0.0 s each way, tanks on.
extends: onedof_base.yaml
scenario: onedof_case2
description: "4.1.3 case 2: delay 0.0 s, tanks on"
channel:
  master_to_slave: {delay_s: 0.0}
  slave_to_master: {delay_s: 0.0}
tanks:
  enabled: true
