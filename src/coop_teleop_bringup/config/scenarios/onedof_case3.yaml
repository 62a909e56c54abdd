# Thesis 4.1.3 case 3: delay 0.2 s each way, tanks off.
extends: onedof_base.yaml
scenario: onedof_case3
description: "4.1.3 case 3: delay 0.2 s, tanks off"
channel:
  master_to_slave: {delay_s: 0.2}
  slave_to_master: {delay_s: 0.2}
tanks:
  enabled: false
