"""Energy tank (2.10)-(2.18): conservation, SETP, saturation, level controller."""

import math

import numpy as np
import pytest

from coop_teleop_channel.tank import EnergyTank, TankConfig
from tunable_checks import assert_refused


def test_every_operation_conserves_energy_to_rounding():
    rng = np.random.default_rng(3)
    tank = EnergyTank(TankConfig(initial_J=2.0, desired_J=1.0, beta=0.05, alpha=3.0, limit=4.0))
    for _ in range(5000):
        received = abs(rng.normal(0, 0.01))
        metered = rng.normal(0, 0.02)
        harvested = abs(rng.normal(0, 0.005))
        tank.exchange(received, metered, harvested)
        tank.saturate(rng.normal(0, 3, size=4), rng.normal(0, 1, size=4), 1e-3)
        tank.level_controller(rng.normal(0, 1, size=3))
        scale = max(1.0, abs(tank.level), tank.ledger.metered, tank.ledger.received)
        assert abs(tank.balance_error()) <= 1e-12 * scale * 10


def test_setp_drives_two_tanks_to_the_same_level_in_free_motion():
    """Remark 1: with f_h = f_e = 0 (nothing metered) and equal beta, levels meet."""
    a = EnergyTank(TankConfig(initial_J=1.0, desired_J=0.1, beta=0.02))
    b = EnergyTank(TankConfig(initial_J=0.0, desired_J=0.1, beta=0.02))
    to_a = to_b = 0.0
    for _ in range(2000):
        sent_a = a.exchange(to_a, 0.0)
        sent_b = b.exchange(to_b, 0.0)
        to_b, to_a = sent_a, sent_b
    total = a.level + b.level + to_a + to_b
    assert total == pytest.approx(1.0, abs=1e-12)
    assert a.level == pytest.approx(b.level, rel=1e-6)
    assert a.level == pytest.approx(0.5 * (1 - 0.02), rel=1e-3)   # half, less what is in flight


def test_setp_with_unequal_beta_balances_the_flows():
    """Unequal fractions settle where the flows balance: E_m^- = E_s^- each sample."""
    a = EnergyTank(TankConfig(initial_J=1.0, beta=0.01))
    b = EnergyTank(TankConfig(initial_J=0.0, beta=0.02))
    to_a = to_b = 0.0
    for _ in range(20000):
        sent_a, sent_b = a.exchange(to_a, 0.0), b.exchange(to_b, 0.0)
        to_b, to_a = sent_a, sent_b
    assert sent_a == pytest.approx(sent_b, rel=1e-6)
    assert a.level > 1.9 * b.level                 # the smaller fraction keeps more


def _drive_mass(tank: EnergyTank, command: float, steps: int, dt: float = 1e-3, mass: float = 0.1):
    """A frictionless mass pushed by the saturated command; the tank meters (2.10) each sample."""
    p = p_prev = v = 0.0
    applied = 0.0
    levels = []
    for _ in range(steps):
        tank.exchange(0.0, tank.meter(np.array([applied]), np.array([p - p_prev])))
        applied = float(tank.saturate(np.array([command]), np.array([v]), dt)[0])
        p_prev = p
        v += applied / mass * dt
        p += v * dt
        levels.append(tank.level)
    return np.array(levels)


def test_saturation_never_lets_the_tank_go_below_zero():
    """A command that would accelerate a light mass forever drains the tank to ~0, never below."""
    for budget in (0.5, 1.0):
        tank = EnergyTank(TankConfig(initial_J=0.05, desired_J=0.1, limit=50.0, budget_fraction=budget))
        levels = _drive_mass(tank, command=50.0, steps=20000)
        assert levels.min() >= 0.0
        assert levels[-1] < 1e-3                  # the energy was really spent
        assert abs(tank.balance_error()) < 1e-12


def test_empty_tank_gives_zero_command_and_full_tank_passes_it():
    cmd = np.array([1.0, -2.0, 3.0])
    empty = EnergyTank(TankConfig(initial_J=0.0, desired_J=1.0))
    assert np.all(empty.saturate(cmd) == 0.0)                      # (2.15a)
    full = EnergyTank(TankConfig(initial_J=5.0, desired_J=1.0))
    np.testing.assert_array_equal(full.saturate(cmd), cmd)        # k_s = 1
    half = EnergyTank(TankConfig(initial_J=0.5, desired_J=1.0))
    np.testing.assert_allclose(half.saturate(cmd), 0.5 * cmd)     # (2.15b) k_s = E / E_d


def test_limit_keeps_the_sign_and_clips_each_component():
    tank = EnergyTank(TankConfig(initial_J=5.0, desired_J=1.0, limit=2.0))
    out = tank.saturate(np.array([1.0, -5.0, 3.0]))              # (2.16), (2.17)
    np.testing.assert_array_equal(out, [1.0, -2.0, 2.0])
    assert tank.last_saturated


def test_level_controller_acts_only_below_the_desired_level_and_opposes_motion():
    tank = EnergyTank(TankConfig(initial_J=0.5, desired_J=1.0, alpha=10.0, limit=100.0))
    v = np.array([0.2, -0.1, 0.0])
    f = tank.level_controller(v)                                   # (2.14)
    np.testing.assert_allclose(f, -10.0 * 0.5 * v)
    assert float(f @ v) < 0.0                                      # damping: takes energy from the operator
    above = EnergyTank(TankConfig(initial_J=1.5, desired_J=1.0, alpha=10.0))
    assert np.all(above.level_controller(v) == 0.0)
    limited = EnergyTank(TankConfig(initial_J=0.0, desired_J=1.0, alpha=1e6, limit=3.0))
    assert np.max(np.abs(limited.level_controller(v))) == pytest.approx(3.0)


def test_disabled_tank_passes_commands_and_still_meters_work():
    tank = EnergyTank(TankConfig(enabled=False, limit=1.0))
    cmd = np.array([10.0, -20.0])
    np.testing.assert_array_equal(tank.saturate(cmd), cmd)
    assert tank.exchange(5.0, 0.25) == 0.0
    assert tank.ledger.metered == 0.25
    assert tank.level == 0.0 and tank.ledger.received == 0.0


@pytest.mark.parametrize('bad', [
    {'beta': 1.5}, {'beta': -0.1}, {'desired_J': 0.0}, {'alpha': -1.0}, {'initial_J': math.nan},
    {'limit': -1.0}, {'budget_fraction': 0.0},
])
def test_bad_configuration_is_rejected_with_the_parameter_named(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        TankConfig(**bad)


def test_unknown_keys_are_named():
    with pytest.raises(ValueError, match='betta'):
        TankConfig.from_dict({'betta': 0.1})


def test_non_finite_inputs_are_rejected_and_change_nothing():
    tank = EnergyTank(TankConfig(initial_J=1.0))
    with pytest.raises(ValueError):
        tank.exchange(math.nan, 0.0)
    with pytest.raises(ValueError):
        tank.exchange(-1.0, 0.0)
    with pytest.raises(ValueError):
        tank.saturate(np.array([math.inf]))
    assert tank.level == 1.0 and tank.balance_error() == 0.0


def test_setp_pauses_while_the_peer_is_silent_and_resumes_when_it_is_heard():
    """An outage must not drain the tanks: only 0 J heartbeats go out while nothing comes back."""
    from coop_teleop_channel.tank_port import TankPort
    from coop_teleop_msgs.energy_codec import EnergySender, decode
    port = TankPort(TankConfig(initial_J=3.0, desired_J=1.0, beta=0.01, peer_timeout_s=0.05), 1, 2)
    sent = []
    for k in range(200):                                   # 200 ms, 1 ms ticks, peer silent
        pkt = port.tick(k * 1_000_000, 0.0)
        sent.append(decode(pkt).energy_j if pkt else None)
    energy = [e for e in sent if e]
    assert len(energy) == 51                               # ticks 0..50 send, then it pauses
    assert port.tank.level > 3.0 * 0.99 ** 51 - 1e-12      # and keeps the rest
    assert sent[-1] == 0.0                                 # a heartbeat, not energy
    peer = EnergySender(2)
    port.receive(peer.pack(0.0, 200_000_000))              # the peer's heartbeat arrives
    pkt = port.tick(200_000_000, 0.0)
    assert decode(pkt).energy_j > 0.0                      # SETP resumes
    assert abs(port.tank.balance_error()) < 1e-12


def test_budget_guard_with_the_mobility_keeps_a_light_link_from_overspending():
    """From rest, tau . qdot dt = 0 predicts no work, but the plant's step moves the mass by
    dt^2 F / m: 50 N on 10 g spends 0.25 J in one sample. Given M^-1 the guard sees it coming."""
    dt, mass, force = 1e-3, 0.01, 50.0

    def run(with_model):
        tank = EnergyTank(TankConfig(initial_J=0.01, desired_J=0.01, limit=50.0))
        p = p_prev = v = 0.0
        applied, levels = 0.0, []
        for _ in range(2000):
            tank.exchange(0.0, tank.meter(np.array([applied]), np.array([p - p_prev])))
            levels.append(tank.level)
            model = dict(mobility=np.array([[1.0 / mass]]), drift=np.zeros(1)) if with_model else {}
            applied = float(tank.saturate(np.array([force]), np.array([v]), dt, **model)[0])
            p_prev = p
            v += applied / mass * dt           # semi-implicit Euler, as PyBullet steps
            p += v * dt
        return np.array(levels), tank

    blind, _ = run(False)
    assert blind.min() < -0.1                  # the velocity-only guard overspends at once
    levels, tank = run(True)
    assert levels.min() >= -1e-15 and levels[-1] < 1e-3 * 0.01   # spent, never below zero
    assert abs(tank.balance_error()) < 1e-12


def test_budget_guard_rejects_non_finite_model_terms():
    tank = EnergyTank(TankConfig(initial_J=1.0, desired_J=1.0))
    for kw in (dict(mobility=np.array([[math.nan]])), dict(drift=np.array([math.inf]))):
        with pytest.raises(ValueError, match='finite'):
            tank.saturate(np.array([1.0]), np.array([0.0]), 1e-3, **kw)


@pytest.mark.parametrize('changes, words', [
    ({'initial_J': 1.0}, ('initial_J', 'not a run-time parameter', 'desired_J')),
    ({'beta': 0.1, 'gamma': 1.0}, ('gamma', 'not a run-time parameter')),
    ({'desired_J': math.nan}, ('desired_J', 'finite')),
    ({'alpha': math.nan}, ('alpha', 'finite')),
    ({'limit': math.nan}, ('limit', 'finite')),
    ({'desired_J': math.inf}, ('desired_J', 'finite')),
    ({'desired_J': 0.0}, ('desired_J', '> 0')),
    ({'beta': 1.5}, ('beta', '<= 1')),
    ({'beta': -0.1}, ('beta', '>= 0')),
    ({'alpha': -1.0}, ('alpha', '>= 0')),
    ({'limit': -2.0}, ('limit', '>= 0')),
    ({'beta': 0.5, 'alpha': 'fast'}, ('alpha', 'expected a number')),
])
def test_a_refused_run_time_change_names_the_key_and_changes_nothing(changes, words):
    assert_refused(EnergyTank(TankConfig(initial_J=2.0, desired_J=1.0, beta=0.2, alpha=3.0, limit=4.0)),
                   changes, words)


def test_a_run_time_change_applies_all_of_a_batch_and_keeps_the_level():
    tank = EnergyTank(TankConfig(initial_J=2.0, desired_J=1.0, beta=0.2, alpha=3.0, limit=4.0))
    assert tank.runtime_parameters() == {'desired_J': 1.0, 'beta': 0.2, 'alpha': 3.0, 'limit': 4.0}
    assert set(tank.runtime_parameters()) == set(EnergyTank.RUNTIME)
    tank.check_parameters({'beta': 0.5})
    assert tank.config.beta == 0.2                                      # a check changes nothing
    tank.apply_parameters({'beta': 0.5, 'desired_J': 3, 'limit': math.inf})
    assert tank.runtime_parameters() == {'desired_J': 3.0, 'beta': 0.5, 'alpha': 3.0, 'limit': math.inf}
    assert tank.level == 2.0 and tank.config.initial_J == 2.0
