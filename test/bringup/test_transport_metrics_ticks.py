"""The transport metrics judge the worst arm at each tick on the ticks every arm reported: in
lockstep that is all of them (the metrics as before, bit for bit), and in real time, where one
arm's controller may skip a tick another ran, the ticks all arms share (a summary, not an error).
A real 1 s floor recording of transport_base; one arm's diagnostics then lose ticks."""

import copy

import numpy as np
import pytest

from coop_teleop_bringup import analysis
from coop_teleop_bringup.floor import run_floor
from coop_teleop_bringup.floor_recording import FloorRecording
from coop_teleop_description.scenario import load_scenario


@pytest.fixture(scope='module')
def recorded():
    sc = load_scenario('transport_base', ['duration_s=1.0'])
    arms = [a.name for a in sc.arms]
    recording = FloorRecording(sc, arms)
    recording.finish(run_floor(sc, observers=(recording,)))
    return sc, analysis.transport_series(recording.messages, sc, arms)


def _drop(series, arm, rows):
    out = copy.deepcopy(series)
    d = out['arms'][arm]['diag']
    keep = np.setdiff1d(np.arange(len(d['t'])), rows)
    out['arms'][arm]['diag'] = {k: v[keep] for k, v in d.items()}
    return out, keep


def test_arms_on_the_same_ticks_give_the_metrics_of_all_ticks(recorded):
    sc, series = recorded
    diags = analysis._common_ticks(series, list(series['arms']))
    assert all(diags[a] is series['arms'][a]['diag'] for a in series['arms'])


def test_an_arm_that_skipped_ticks_is_judged_on_the_ticks_all_arms_share(recorded):
    sc, series = recorded
    first, second = list(series['arms'])
    skipped, keep = _drop(series, second, [100, 101, 555])
    both, _ = _drop(skipped, first, [100, 101, 555])       # the same ticks gone from every arm
    assert analysis.transport_metrics(skipped, sc) == analysis.transport_metrics(both, sc)
    full = analysis.transport_metrics(series, sc)
    assert analysis.transport_metrics(skipped, sc)['grasp_force_error_rms'] != full['grasp_force_error_rms']


def test_arms_with_no_tick_in_common_are_refused(recorded):
    sc, series = recorded
    first, second = list(series['arms'])
    n = len(series['arms'][first]['diag']['t'])
    a, _ = _drop(series, first, np.arange(0, n, 2))
    b, _ = _drop(a, second, np.arange(1, n, 2))
    with pytest.raises(ValueError, match='no common tick'):
        analysis.transport_metrics(b, sc)
