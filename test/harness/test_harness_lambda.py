"""Why Table 4.2's Λ_k = Γ_k = 100 breaks the Theorem 2 harness (harness_kinematic), and when it does not.

Theorem 2's V̇_k = -f̃_fᵀK_v f̃_f - γ_ε|ε|² (3.30) holds for any Γ_k > 0, but only while the estimated
Jacobian Ĵ(q; b̂) keeps full rank (u = Ĵ†(v + w1) of (3.16) exists). V_k bounds b̃ only through
½ b̃ᵀΓ_k⁻¹b̃ ≤ V_k(0), i.e. ‖b̃‖ ≤ √(2 Γ_k V_k(0)): with the scenario's 8 N initial force error
(V_k(0) = 0.128 J, almost all of it the contact springs' Δ) that is 0.51 m at Γ_k = 1 and 5.1 m at
Γ_k = 100, while b̂ = (b₁, 0, 0), 0.39 m from the true b = (0.39, 0.33, 0.21) m, already makes Ĵ
singular. With Γ_k = 100 the Wᵀf̃ term of (3.15) throws b̂ through that set within tens of
milliseconds; there u grows without bound and the sampled V_k jumps, and a smaller step only
gets the trajectory closer to the singularity (min σ(Ĵ) 4.5e-3 at 1 ms, 4.2e-4 at 0.1 ms).

Measured with ``python tools/thesis_gains.py --harness`` (1 s runs; docs/results.md). Here 0.3 s,
logged at every step; the bounds are stated next to each assertion.
"""

import numpy as np
import pytest
import yaml

from coop_teleop_bringup.harness import run_harness
from coop_teleop_description import config_dir

DURATION_S = 0.3
NEAR_SINGULAR = 0.05          # σ_min(Ĵ) at q0 with b̂(0) = 1.1 b is 0.33


def run(tmp_path, dt, gamma_k, squeeze_N=None, **gains):
    d = yaml.safe_load((config_dir() / 'scenarios' / 'harness_kinematic.yaml').read_text())
    d.update(dt_s=dt, duration_s=DURATION_S, log_every=1)
    d['controller']['gains'].update(Gamma_k=gamma_k, **gains)
    if squeeze_N is not None:
        d['object']['initial_squeeze_N'] = squeeze_N
    s = run_harness(d, out_dir=tmp_path)
    with np.load(tmp_path / 'timeseries.npz') as ts:
        return s, ts['V_k'], ts['jacobian_sigma_min'].min(axis=1)      # per step, the worse arm


def test_the_printed_gain_raises_V_k_only_where_the_estimated_jacobian_is_near_singular(tmp_path):
    s, V, sigma = run(tmp_path, 0.001, 100.0)
    assert s['initial']['f_tilde_norm'] == pytest.approx([8.0, 8.0])
    assert not s['checks']['storage_non_increasing']['pass']
    assert s['storage']['V_k']['sum_increases_rel'] > 1.0                # 2.07 measured
    assert sigma[0] == pytest.approx(0.326, abs=1e-3) and sigma.min() < 0.01      # 4.5e-3 measured
    rise = np.diff(V)
    up = rise > 0
    near = sigma[:-1] < NEAR_SINGULAR
    # the sum of V_k's increases is at steps where Ĵ is near-singular: 99.7 % at 1 and 0.5 ms, all at 0.1 ms (1 s)
    assert rise[up & near].sum() > 0.99 * rise[up].sum()
    assert max(s['jacobian_sigma_min']) < NEAR_SINGULAR                  # both arms get there


def test_the_printed_gain_keeps_V_k_non_increasing_when_V_k0_cannot_reach_a_singular_jacobian(tmp_path):
    """Same Γ_k = 100 and step; the object starts squeezed at the 10 N grasp force, so f̃(0) = 0 and
    V_k(0) is the estimate term and the object's kinetic energy only: √(2 Γ_k V_k(0)) = 0.083 m."""
    broken, _, _ = run(tmp_path / 'printed', 0.0005, 100.0)
    s, V, sigma = run(tmp_path / 'grasped', 0.0005, 100.0, squeeze_N=10.0)
    assert broken['storage']['V_k']['sum_increases_rel'] > 1.0          # 19.6 measured, same gain and step
    assert max(s['initial']['f_tilde_norm']) < 1e-9
    assert s['checks']['storage_non_increasing']['pass']                # sum of increases ≤ 1e-3 V_k(0)
    assert s['storage']['V_k']['sum_increases_rel'] < 1e-4               # 5e-5 over 1 s (0.012 at 1 ms)
    assert sigma.min() > 0.25                                            # 0.298 measured
    radius = np.sqrt(2.0 * 100.0 * V[0])
    assert radius < 0.39 / 4                                             # the nearest singular b̂ is 0.39 m away
    assert V.max() == V[0] and V[-1] < 0.2 * V[0]


def test_a_fast_prediction_loop_alone_keeps_V_k_non_increasing(tmp_path):
    """Γ_k = 1 with γ_ε = 100: the prediction term Γ_k γ_ε Zᵀε is as fast as with Γ_k = 100, the
    force term Γ_k Wᵀf̃ is 100 times weaker: b̂ stays near b, so the printed Λ_k fails through Wᵀf̃."""
    s, V, sigma = run(tmp_path, 0.001, 1.0, Gamma_eps=100.0)
    assert s['checks']['storage_non_increasing']['pass']
    assert s['storage']['V_k']['sum_increases_rel'] < 1e-5               # 1.1e-7 over 1 s
    assert sigma.min() > 0.25                                            # 0.29 measured over 1 s
    assert max(s['final']['b_rel_error']) < 0.15                         # from 0.10
