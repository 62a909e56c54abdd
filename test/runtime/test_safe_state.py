"""The safe-state machine and the smooth ramp every core shares (coop_teleop_runtime.safe_state)."""

import numpy as np
import pytest

from coop_teleop_runtime.safe_state import SafeState, SafeStateMachine, Ramp, smooth_step


def test_smooth_step_has_no_kink_at_either_end():
    s = np.linspace(0.0, 1.0, 1001)
    y = np.array([smooth_step(x) for x in s])
    assert y[0] == 0.0 and y[-1] == 1.0
    assert np.all(np.diff(y) > 0)                                 # monotone
    h = 1e-6
    assert abs(smooth_step(h) - smooth_step(0.0)) / h < 1e-5      # slope 0 at both ends
    assert abs(smooth_step(1.0) - smooth_step(1.0 - h)) / h < 1e-5
    assert np.allclose(y + y[::-1], 1.0)                          # symmetric about (1/2, 1/2)


def test_the_ramp_reaches_one_in_its_duration_and_restarts():
    r = Ramp(duration_s=0.01, dt=0.001, start=0.0)
    assert not r.done and r.value == 0.0
    values = [r.advance() for _ in range(9)]
    assert not r.done
    values += [r.advance() for _ in range(2)]              # 10 samples, one more for the rounding of 10 x 0.1
    assert r.done and values[-1] == 1.0
    assert all(b > a for a, b in zip(values[:10], values[1:10]))
    assert r.advance() == 1.0                                     # stays at one
    r.restart()
    assert not r.done and r.value == 0.0
    assert Ramp(2.0, 0.001).done                            # starts done unless told


def test_the_ramp_is_the_formula_the_cores_used_bit_for_bit():
    dt, T = 0.001, 2.0
    r, s = Ramp(T, dt, start=0.0), 0.0
    for _ in range(2500):
        s = min(1.0, s + dt / T)
        assert r.advance() == s * s * (3.0 - 2.0 * s)


def test_the_ramp_refuses_a_step_that_is_not_positive():
    with pytest.raises(ValueError, match='dt'):
        Ramp(1.0, 0.0)


def test_every_change_is_reported_once_and_kept():
    seen = []
    m = SafeStateMachine('arm', SafeState.WAITING, on_transition=seen.append)
    assert m.safe
    assert m.to(SafeState.BLENDING, 10, 'first command')
    assert not m.to(SafeState.BLENDING, 11, 'still blending')     # no change, no report
    assert m.to(SafeState.RUNNING, 2_000_000_000, 'in charge')
    assert not m.safe
    assert [(t.before, t.after) for t in seen] == [(SafeState.WAITING, SafeState.BLENDING),
                                                   (SafeState.BLENDING, SafeState.RUNNING)]
    d = m.as_dict()
    assert d['state'] == 'running' and d['transitions'][1] == {'t_s': 2.0, 'from': 'blending', 'to': 'running',
                                                              'reason': 'in charge'}


def test_a_linear_ramp_and_a_duration_changed_while_it_runs():
    from coop_teleop_runtime.safe_state import linear
    r = Ramp(1.0, 0.25, start=0.0, shape=linear)
    assert [r.advance() for _ in range(2)] == [0.25, 0.5]
    r.duration_s = 0.5                                            # a run-time parameter change
    assert r.advance() == 1.0 and r.done


def test_the_master_clutch_holds_then_blends_back_linearly():
    """MasterSide: open clutch -> HOLDING (zero velocity sent), closed -> BLENDING over
    clutch_ramp_s with the velocity scaled linearly, then RUNNING."""
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_master.master_side import MasterSide
    side = MasterSide(load_scenario('transport_base'), clutch_ramp_s=0.01)
    dt_ns = int(round(side.dt * 1e9))
    k = 0

    def tick():
        nonlocal k
        out = side.tick(k * dt_ns)
        side.advance()
        k += 1
        return out
    for _ in range(200):
        tick()
    assert side.state.state is SafeState.RUNNING and not side.state.history
    side.set_clutch(False)
    assert np.all(tick().velocity == 0.0) and side.state.state is SafeState.HOLDING
    side.set_clutch(True)
    blends = []
    for _ in range(11):                                           # 10 x 0.1 rounds to just under 1: one more
        live = side.model.outputs()[1].copy()
        out = tick()
        blends.append(float(np.linalg.norm(out.velocity) / np.linalg.norm(live)))
    assert [tr.after for tr in side.state.history] == [SafeState.HOLDING, SafeState.BLENDING, SafeState.RUNNING]
    assert np.allclose(blends, np.minimum(np.arange(1, 12) / 10, 1.0), atol=1e-9)   # linear over 10 samples
