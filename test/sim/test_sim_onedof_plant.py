"""Tests of the 1-DOF PyBullet slave of thesis section 4.1.3 (eqs. 4.18b, 4.21)."""

import math

import numpy as np
import pytest

from coop_teleop_sim.onedof_plant import OneDofPlant, wall_force

FAR = 1.0e3  # wall position that is never reached (free motion)


def run(plant, forces):
    return [plant.step(f) for f in forces]


def test_free_motion_is_exactly_semi_implicit_euler_without_hidden_damping():
    """PyBullet must integrate m v' = F - b v with nothing else: v+ = v + dt F/m, p+ = p + dt v+."""
    m, b, dt, F = 1.0, 1.0, 1e-3, 2.0
    with OneDofPlant(mass=m, damping=b, wall_position=FAR, dt=dt) as pl:
        p_ref, v_ref = 0.0, 0.0
        for _ in range(2000):
            s = pl.step(F)
            v_ref = v_ref + dt * (F - b * v_ref) / m
            p_ref = p_ref + dt * v_ref
            assert abs(s.p - p_ref) < 1e-9 and abs(s.v - v_ref) < 1e-9
        assert s.f_e == 0.0 and not s.in_contact


def test_free_motion_matches_analytic_mass_damper_first_order_in_dt():
    """m p'' + b p' = F from rest: v = F/b (1 - e^{-bt/m}), p = F t/b - F m/b² (1 - e^{-bt/m}).

    Measured at t = 2 s, F = 2 N, m = b = 1: |Δp| = 1.46e-3 m, |Δv| = 2.7e-4 m/s at
    dt = 1e-3 (first order: ten times less at dt = 1e-4).  Tolerance: 2e-3 / 4e-4.
    """
    m, b, F, T = 1.0, 1.0, 2.0, 2.0
    errs = []
    for dt in (1e-3, 1e-4):
        with OneDofPlant(mass=m, damping=b, wall_position=FAR, dt=dt) as pl:
            s = run(pl, [F] * int(round(T / dt)))[-1]
        assert s.t == pytest.approx(T, abs=1e-12)
        e = math.exp(-b * T / m)
        errs.append((abs(s.p - (F * T / b - F * m / b**2 * (1 - e))), abs(s.v - F / b * (1 - e))))
    assert errs[0][0] < 2e-3 and errs[0][1] < 4e-4
    assert errs[1][0] < errs[0][0] / 8 and errs[1][1] < errs[0][1] / 8  # O(dt) convergence


def test_other_mass_and_damping_values():
    m, b, dt, F = 2.5, 0.3, 1e-3, -1.0
    with OneDofPlant(mass=m, damping=b, wall_position=FAR, dt=dt, p0=0.1, v0=0.2) as pl:
        p_ref, v_ref = 0.1, 0.2
        for _ in range(500):
            s = pl.step(F)
            v_ref += dt * (F - b * v_ref) / m
            p_ref += dt * v_ref
        assert s.p == pytest.approx(p_ref, abs=1e-10) and s.v == pytest.approx(v_ref, abs=1e-10)


def test_wall_force_function_is_eq_4_21():
    k, be, pw = 25.0, 10.0, 0.15
    assert wall_force(0.10, 1.0, pw, k, be) == 0.0
    assert wall_force(0.15, 1.0, pw, k, be) == 0.0           # continuous at first touch
    pu, v = 0.02, 0.3
    assert wall_force(pw + pu, v, pw, k, be) == pytest.approx(-k * pu - be * pu * v)
    assert wall_force(pw + pu, -v, pw, k, be) == pytest.approx(-k * pu + be * pu * v)


def test_plant_reports_wall_force_of_its_state_and_settles_at_static_equilibrium():
    """Pushing with f_s = 1 N against k_e = 25 N/m settles at p_u = 0.04 m, f_e = -1 N."""
    with OneDofPlant(dt=1e-3) as pl:
        states = run(pl, [1.0] * 20000)
    touched = False
    for s in states:
        pu = max(0.0, s.p - 0.15)
        assert s.p_u == pytest.approx(pu, abs=0, rel=0)
        assert s.f_e_true == pytest.approx(-25.0 * pu - 10.0 * pu * s.v, abs=1e-14)
        assert s.f_e == s.f_e_true                            # no noise requested
        touched |= s.in_contact
    assert touched
    last = states[-1]
    assert last.p == pytest.approx(0.19, abs=1e-6)
    assert last.f_e_true == pytest.approx(-1.0, abs=1e-5)
    assert abs(last.v) < 1e-6


def test_energy_balance_to_integrator_tolerance():
    """work_in = ΔKE + dissipated (damping + wall) + ΔP_wall up to the integrator's error.

    Semi-implicit Euler with explicit forces: the residual is O(dt) in total.
    Measured (pressing 0.13 m into the wall, 0.71 J put in): max |residual| over the
    run 3.0e-4 J at dt = 1e-3 and 3.0e-5 J at dt = 1e-4.  Tolerance: 0.5 J/s · dt.
    """
    worst = []
    for dt in (1e-3, 1e-4):
        with OneDofPlant(dt=dt, p0=0.05) as pl:
            n = int(round(5.0 / dt))
            max_res, max_pot = 0.0, 0.0
            for k in range(n):
                t = k * dt
                pl.step(1.0 + 0.5 * math.sin(3 * t) if t < 3.0 else -0.5)
                en = pl.energy
                max_res = max(max_res, abs(en.residual))
                max_pot = max(max_pot, en.wall_potential)
            e = pl.energy
        assert max_pot > 0.1                                    # really pressed the wall
        assert e.work_in > 0.5 and e.dissipated_damping > 0.1 and e.dissipated_wall > 0.01
        assert e.stored + e.dissipated == pytest.approx(e.work_in, abs=0.5 * dt)
        assert max_res < 0.5 * dt
        worst.append(max_res)
    assert worst[1] < worst[0] / 5                              # first order in dt


def test_work_done_is_actuator_work():
    # work_done is the actuator work
    with OneDofPlant(wall_position=FAR) as pl:
        run(pl, [1.0] * 100)
        assert pl.work_done == pytest.approx(1.0 * pl.state.p)


def test_same_seed_identical_trajectory_and_noise_statistics():
    def traj(seed, std=0.05):
        with OneDofPlant(force_noise_std=std, seed=seed) as pl:
            return np.array([(s.p, s.v, s.f_e, s.f_e_true) for s in run(pl, [1.0] * 3000)])

    a, b, c = traj(3), traj(3), traj(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 2], c[:, 2])
    assert np.array_equal(a[:, :2], c[:, :2])            # noise is a reading only
    noise = a[:, 2] - a[:, 3]
    assert np.std(noise) == pytest.approx(0.05, rel=0.1)
    assert abs(np.mean(noise)) < 0.01
    # reset with the seed replays the same readings
    with OneDofPlant(force_noise_std=0.05, seed=3) as pl:
        first = [pl.step(1.0).f_e for _ in range(10)]
        pl.reset(0.0, seed=3)
        again = [pl.step(1.0).f_e for _ in range(10)]
    assert first == again


def test_two_plants_coexist_independently():
    with OneDofPlant(wall_position=FAR) as a, OneDofPlant(wall_position=FAR, mass=2.0) as b:
        assert a.physics_client != b.physics_client
        for _ in range(100):
            sa, sb = a.step(1.0), b.step(-1.0)
        assert sa.v > 0 > sb.v and abs(sa.v) > abs(sb.v)


@pytest.mark.parametrize('kwargs', [dict(mass=0), dict(mass=-1), dict(damping=-1),
                                    dict(wall_stiffness=-1), dict(wall_damping=-0.1),
                                    dict(dt=0), dict(force_noise_std=-1), dict(p0=float('nan')),
                                    dict(mass='heavy')])
def test_bad_constructor_arguments_raise(kwargs):
    with pytest.raises(ValueError):
        OneDofPlant(**kwargs)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), None, 'x'])
def test_non_finite_force_rejected_without_integrating(bad):
    with OneDofPlant() as pl:
        pl.step(0.5)
        before = pl.state
        with pytest.raises(ValueError):
            pl.step(bad)
        assert pl.state == before
        assert pl.step(0.5).t == pytest.approx(2 * pl.dt)
