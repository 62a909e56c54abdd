# Thesis 4.1.3 case 4: delay 0.2 s each way, tanks on.
extends: onedof_base.yaml
scenario: onedof_case4
description: "4.1.3 case 4: delay 0.2 s, tanks on"
channel:
  master_to_slave: {delay_s: 0.2}
  slave_to_master: {delay_s: 0.2}
tanks:
  enabled: true
