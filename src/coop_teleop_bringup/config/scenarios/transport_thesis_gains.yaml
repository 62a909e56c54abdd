# The transport of 4.1.4 with the printed gains of Table 4.2 unchanged
# (K_d = 20, lambda_k = 1). With the planar3 inertias of config/robots and a
# 1 kHz sample, K_d = 20 is at the stability limit of the sampled damper
# (dt K_d / min eig(M) ~ 2) and the run diverges within seconds; see the
# docs/deviations.md ("Gains"). transport_base.yaml holds the tuned values.
extends: transport_base.yaml
scenario: transport_thesis_gains
description: 4.1.4 with Table 4.2 gains as printed (diverges at 1 kHz with planar3)
controller:
  gains: {K_v: 0.01, lambda_k: 1.0, K_d: 20.0, Gamma_k: 100.0, Gamma_eps: 1.0, Gamma_d: 100.0}
