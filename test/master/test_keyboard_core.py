"""The keyboard's gamepad state, ROS-free (coop_teleop_master/keyboard.py): terminal bytes -> keys,
keys -> Joy axes and buttons, the hold times on an injected clock, the bounds; and that the master's
own joy mapping (devices.joy_sample) reads that state as the key meant: direction, grasp, deadman.
"""

import numpy as np
import pytest

from coop_teleop_description.scenario import load_scenario
from coop_teleop_description.scenario_model import JoyDevice
from coop_teleop_master.devices import joy_sample
from coop_teleop_master.keyboard import HOLD_S, REPEAT_HOLD_S, KeyboardJoy, KeyDecoder

MAX_SPEED = JoyDevice().max_speed_mps


def sample(kb: KeyboardJoy, t: float):
    """What the master takes from the keyboard's Joy at ``t`` (its own mapping code)."""
    return joy_sample(kb.mapping, kb.axes(t), kb.buttons(t), 0)


# ---------------------------------------------------------------------------- bytes -> keys

def test_decoder_reads_letters_arrows_pages_and_ctrl_c():
    d = KeyDecoder()
    assert d.feed(b'wAsd +-q') == ['w', 'a', 's', 'd', ' ', '+', '-', 'q']
    assert d.feed(b'\x1b[A\x1b[B\x1b[C\x1b[D\x1bOA\x1b[5~\x1b[6~\x03') == [
        'up', 'down', 'right', 'left', 'up', 'pgup', 'pgdn', 'ctrl-c']


def test_decoder_completes_a_sequence_split_over_reads_and_drops_unknown_ones():
    d = KeyDecoder()
    assert d.feed(b'w\x1b[') == ['w']
    assert d.feed(b'C') == ['right']
    assert d.feed(b'\x1b[15~d') == ['d']           # F5: no action, dropped whole
    assert d.feed(b'\x1b') == []                   # a lone Esc waits for the next read ...
    d.flush()                                      # ... which brought nothing: dropped
    assert d.feed(b'[A') == ['[', 'a']             # so these are plain keys again
    assert d.feed(b'\x1bw') == ['w']               # Alt+w: the key


# ---------------------------------------------------------------------------- keys -> the master's sample

@pytest.mark.parametrize('key, direction', [('w', (0, 1)), ('up', (0, 1)), ('s', (0, -1)), ('down', (0, -1)),
                                            ('d', (1, 0)), ('right', (1, 0)), ('a', (-1, 0)), ('left', (-1, 0))])
def test_a_direction_key_drives_the_master_that_way_at_full_speed(key, direction):
    kb = KeyboardJoy()
    kb.press(' ', 0.0)
    kb.press(key, 0.0)
    s = sample(kb, 0.1)
    assert s.deadman
    np.testing.assert_allclose(s.velocity, MAX_SPEED * np.array(direction, dtype=float))
    assert s.grasp_rate == 0.0


def test_the_state_has_the_size_and_values_the_master_accepts():
    kb = KeyboardJoy()
    axes, buttons = kb.axes(0.0), kb.buttons(0.0)
    assert len(axes) == 8 and len(buttons) == 11      # as joy_node reports an Xbox-style pad
    assert axes == [0.0] * 8 and buttons == [0] * 11
    for key in ('w', 'd', '+', ' '):
        kb.press(key, 0.0)
    assert set(kb.axes(0.1)) <= {-1.0, 0.0, 1.0} and set(kb.buttons(0.1)) <= {0, 1}
    s = sample(kb, 0.1)                               # diagonal: bounded by the master to its max speed
    assert np.linalg.norm(s.velocity) == pytest.approx(MAX_SPEED)


def test_the_status_line_says_what_the_master_makes_of_the_state():
    kb = KeyboardJoy()
    assert kb.status(0.0) == 'velocity (e1, e2) (+0.000, +0.000) m/s | grasp +0.0 N/s | clutch released (slaves hold)'
    for key in ('w', 'd', '+', ' '):
        kb.press(key, 0.0)
    assert kb.status(0.1) == 'velocity (e1, e2) (+0.035, +0.035) m/s | grasp +5.0 N/s | clutch ENGAGED (driving)'


def test_space_toggles_the_deadman_and_it_starts_released():
    kb = KeyboardJoy()
    kb.press('w', 0.0)
    assert not sample(kb, 0.1).deadman and not kb.clutch_engaged
    kb.press(' ', 0.1)
    assert sample(kb, 0.2).deadman
    kb.press(' ', 0.2)
    assert not sample(kb, 0.3).deadman


def test_grasp_keys_hold_the_master_grasp_buttons():
    kb, rate = KeyboardJoy(), JoyDevice().grasp_rate_N_s
    for key, sign in (('+', 1), ('=', 1), ('pgup', 1), ('-', -1), ('_', -1), ('pgdn', -1)):
        kb.press(key, 10.0)
        assert sample(kb, 10.1).grasp_rate == sign * rate, key
        assert np.all(sample(kb, 10.1).velocity == 0.0)
    kb.press('+', 20.0)
    kb.press('-', 20.1)                              # the other way takes over at once
    assert sample(kb, 20.2).grasp_rate == -rate
    assert sample(kb, 20.1 + HOLD_S + 0.01).grasp_rate == 0.0


def test_the_other_key_of_an_axis_takes_over_and_axes_are_independent():
    kb = KeyboardJoy()
    kb.press('w', 0.0)
    kb.press('d', 0.1)
    assert kb.value('e2', 0.2) == 1 and kb.value('e1', 0.2) == 1
    kb.press('s', 0.3)
    assert kb.value('e2', 0.35) == -1 and kb.value('e1', 0.35) == 1


# ---------------------------------------------------------------------------- hold times

def test_a_press_holds_for_hold_s_then_falls_back_to_zero():
    kb = KeyboardJoy(hold_s=0.5, repeat_hold_s=0.1)
    kb.press('w', 100.0)
    assert kb.value('e2', 100.0) == 1 and kb.value('e2', 100.499) == 1
    assert kb.value('e2', 100.5) == 0 and kb.axes(100.6) == [0.0] * kb.n_axes


def test_autorepeat_keeps_holding_and_a_let_go_key_ends_soon_after_its_last_repeat():
    kb = KeyboardJoy(hold_s=0.5, repeat_hold_s=0.1)
    kb.press('d', 0.0)
    repeats = 0.4 + 0.03 * np.arange(100)           # the terminal repeats from 0.4 s every 30 ms
    for t in repeats:
        kb.press('d', float(t))
        assert kb.value('e1', float(t) + 0.09) == 1
    last = float(repeats[-1])
    assert kb.value('e1', last + 0.099) == 1
    assert kb.value('e1', last + 0.1) == 0          # repeat_hold_s after the last repeat, not hold_s
    # the short repeat hold never cuts the first press's hold short
    kb.press('a', 10.0)
    kb.press('a', 10.05)
    assert kb.value('e1', 10.45) == -1 and kb.value('e1', 10.5) == 0


def test_a_key_after_its_hold_ran_out_is_a_new_press():
    kb = KeyboardJoy(hold_s=0.5, repeat_hold_s=0.1)
    kb.press('s', 0.0)
    kb.press('s', 1.0)
    assert kb.value('e2', 1.45) == -1 and kb.value('e2', 1.5) == 0


def test_release_all_lets_everything_go():
    kb = KeyboardJoy()
    for key in ('w', 'a', '+', ' '):
        kb.press(key, 0.0)
    kb.release_all()
    assert kb.axes(0.0) == [0.0] * kb.n_axes and kb.buttons(0.0) == [0] * kb.n_buttons


def test_quit_keys_and_unknown_keys():
    for key in ('q', 'ctrl-c'):
        kb = KeyboardJoy()
        kb.press(key, 0.0)
        assert kb.quit
    kb = KeyboardJoy()
    for key in ('x', '1', 'f5', '['):
        kb.press(key, 0.0)
    assert not kb.quit and kb.axes(0.0) == [0.0] * kb.n_axes and kb.buttons(0.0) == [0] * kb.n_buttons


@pytest.mark.parametrize('hold_s, repeat_hold_s', [(0.0, 0.1), (0.5, -1.0), (float('nan'), 0.1)])
def test_a_hold_time_that_is_not_positive_is_refused(hold_s, repeat_hold_s):
    with pytest.raises(ValueError, match='hold_s'):
        KeyboardJoy(hold_s=hold_s, repeat_hold_s=repeat_hold_s)


# ---------------------------------------------------------------------------- another mapping

def test_a_scenario_mapping_moves_the_keys_with_it():
    """The mapping of the scenario the master runs: another deadman, a flipped axis, grasp on an axis."""
    sc = load_scenario('transport_base', ['master.operator.device=joy', 'master.operator.joy.deadman_button=9',
                                          'master.operator.joy.scale_e2=-1', 'master.operator.joy.grasp_axis=5',
                                          'master.operator.joy.axis_e1=3'])
    kb = KeyboardJoy(sc.master.operator.joy)
    for key in (' ', 'w', 'd', '-'):
        kb.press(key, 0.0)
    assert kb.buttons(0.1)[9] == 1 and kb.buttons(0.1)[4] == 0
    assert kb.axes(0.1)[1] == -1.0 and kb.axes(0.1)[5] == -1.0 and kb.axes(0.1)[3] == -1.0   # scale_e1 -1: +e1 is -1
    assert kb.buttons(0.1)[3] == 0 and kb.buttons(0.1)[0] == 0     # the grasp buttons are not read
    s = sample(kb, 0.1)
    assert s.deadman and s.grasp_rate == -sc.master.operator.joy.grasp_rate_N_s
    assert s.velocity[0] > 0 and s.velocity[1] > 0
    assert REPEAT_HOLD_S < HOLD_S
