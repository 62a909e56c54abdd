# The transport of 4.1.4 with the gains of Table 4.2 as printed: K_v 0.01,
# lambda_k 1, K_d 20, Lambda_d = Gamma_d 100, Lambda_k = Gamma_k 100 (Gamma_eps 1:
# (3.42) unweighted), and the tanks' beta 0.01, alpha 20, H_d 2 of transport_base.
# The sampled damper -K_d sigma needs dt K_d / min eig M(q) < 2; min eig M of
# planar3 at q0 is ~0.010 kg m^2, so K_d = 20 is at 1.98 at 1 kHz and a contact
# opens within 1-2 s. At dt = 0.5 ms (0.99) the printed gains keep the grasp for
# 80 s; docs/results.md ("Table 4.2 as printed") has the 4.1.4 criteria and the
# dt study (python tools/thesis_gains.py). transport_base holds the tuned 1 kHz values.
extends: transport_base.yaml
scenario: transport_thesis_gains
description: 4.1.4 with Table 4.2 gains as printed, at dt 0.5 ms (stable; 1 ms is not)
dt_s: 0.0005
controller:
  gains: {K_v: 0.01, lambda_k: 1.0, K_d: 20.0, Gamma_k: 100.0, Gamma_eps: 1.0, Gamma_d: 100.0}
