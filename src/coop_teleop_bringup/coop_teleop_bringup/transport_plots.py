"""Figures of a cooperative-transport run, after Figs. 4.12 and 4.13 of the thesis (4.1.4).

:func:`plot_transport` writes three PNGs into the results folder:

* ``transport_errors.png`` (Fig. 4.12): object position and path (with the
  position the desired velocity integrates to), object velocity error
  (plant ground truth minus the desired velocity the slaves apply) and the
  grasp force error f~ of every arm;
* ``transport_adaptation.png`` (Fig. 4.13): tracking error sigma, prediction
  error epsilon, kinematic parameter error b^ - b and the relative change of
  the dynamic estimate a^ of every arm;
* ``transport_energy.png``: tank levels, the energy each tank sent, received
  and metered out, saturation activity, and the master side (penetration,
  grasp force f_h, reflected force).

Input is a Recorder or any callable ``messages(topic) -> [(t_ns, msg)]``
(:func:`coop_teleop_bringup.bagio.open_bag`). matplotlib's Agg backend only.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coop_teleop_description.scenario_model import Scenario  # noqa: E402
from coop_teleop_msgs import topics  # noqa: E402

from . import analysis  # noqa: E402

F = analysis.F
AXIS = 'xyz'
DPI = 100
ARM_STYLES = ('-', '--', ':', '-.')


def messages_of(source):
    """The ``messages(topic)`` callable of a Recorder (its method), or the callable itself."""
    return source if callable(source) else source.messages


def _stamp_index(t_ref: np.ndarray, t: np.ndarray):
    """Indices (into t_ref, into t) of the samples with the same stamp (1 us resolution)."""
    a = np.round(np.asarray(t_ref) * 1e6).astype(np.int64)
    b = np.round(np.asarray(t) * 1e6).astype(np.int64)
    _, ia, ib = np.intersect1d(a, b, return_indices=True)
    return ia, ib


def _window_s(t: np.ndarray) -> float:
    """Averaging window of the running means: 0.1 s, longer for long runs (1/200 of the run)."""
    return max(0.1, (float(t[-1] - t[0]) if len(t) > 1 else 0.0) / 200.0)


def _running_mean(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """Centred running mean of x over window_s (shorter windows at the ends)."""
    if len(t) < 3:
        return x
    dt = float(np.median(np.diff(t))) or 1e-3
    w = max(1, int(round(window_s / dt)))
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(len(x))
    lo = np.clip(i - w // 2, 0, len(x))
    hi = np.clip(i + w - w // 2, 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def _noisy(ax, t, x, n: int, label: str, log: bool = False) -> None:
    """A noisy norm: the raw samples faint, their running mean on top (same colour)."""
    plot = ax.semilogy if log else ax.plot
    win = _window_s(t)
    line, = plot(t, np.where(x > 0, x, np.nan) if log else x, _style(n), lw=0.6, alpha=0.35)
    plot(t, _running_mean(t, x, win), _style(n), lw=1.6, color=line.get_color(),
         label=f'{label} ({1e3 * win:.0f} ms mean; raw faint)')


def _style(i: int) -> str:
    return ARM_STYLES[i % len(ARM_STYLES)]


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f'no {what} recorded', ha='center', va='center', transform=ax.transAxes, color='0.4')


def _finish(fig, title: str, path: Path) -> Path:
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _title(scenario: Scenario, what: str) -> str:
    desc = scenario.description
    return f'{scenario.scenario}: {what}' + (f'\n{desc}' if desc else '')


# ----------------------------------------------------------------------------- (a) errors
def _desired_position(series: dict, d0: dict | None):
    """(t, p_o^d) in the task axes: p_o at the first diagnostics stamp + integral of pdot_o^d."""
    t_o, p_o = series['object']
    if d0 is None or not len(d0['t']) or not len(t_o):
        return None
    axes_idx = series['arms'][next(iter(series['arms']))]['task_axes']
    t = d0['t']
    start = p_o[min(np.searchsorted(t_o, t[0] - 1e-9), len(t_o) - 1), axes_idx]
    dt = np.diff(t, prepend=t[0])
    # the applied velocity is held over each tick: p^d[k] = p^d[k-1] + pdot^d[k-1] dt
    steps = np.vstack([np.zeros((1, d0['pdot_o_d'].shape[1])), d0['pdot_o_d'][:-1] * dt[1:, None]])
    return t, start + np.cumsum(steps, axis=0)


def _position_panels(a_p, a_path, a_pe, series: dict, axes_idx: list, des) -> None:
    """Object position against the integrated desired position, its path in the plane, the error."""
    t_o, p_o = series['object']
    if len(t_o):
        for c, k in enumerate(axes_idx):
            line, = a_p.plot(t_o, p_o[:, k], label=f'$p_{{o,{AXIS[k]}}}$ (plant)')
            if des is not None:
                a_p.plot(des[0], des[1][:, c], '--', color=line.get_color(), lw=1,
                         label=f'$p_{{o,{AXIS[k]}}}^d$ (integrated desired velocity)')
        a_p.legend(fontsize=8, loc='best')
        i, j = (axes_idx[0], axes_idx[1]) if len(axes_idx) >= 2 else (0, 1)
        a_path.plot(p_o[:, i], p_o[:, j], label='object (plant)')
        if des is not None and len(axes_idx) >= 2:
            a_path.plot(des[1][:, 0], des[1][:, 1], '--', lw=1, label='desired (integrated)')
        a_path.plot(p_o[0, i], p_o[0, j], 'ko', ms=4, label='start')
        a_path.set_aspect('equal', adjustable='datalim')
        a_path.legend(fontsize=8, loc='best')
        a_path.set_xlabel(f'{AXIS[i]} [m]')
        a_path.set_ylabel(f'{AXIS[j]} [m]')
    else:
        for a in (a_p, a_path):
            _no_data(a, 'object pose')
    if des is not None and len(t_o):
        io, idg = _stamp_index(t_o, des[0])
        for c, k in enumerate(axes_idx):
            a_pe.plot(t_o[io], 1e3 * (p_o[io, k] - des[1][idg, c]), label=f'{AXIS[k]}')
        a_pe.axhline(0.0, color='k', lw=0.6)
        a_pe.legend(fontsize=8, loc='best')
    else:
        _no_data(a_pe, 'object pose / diagnostics')
    a_p.set_title('object position')
    a_p.set_ylabel('position [m]')
    a_path.set_title('object path in the plane')
    a_pe.set_title(r'object position error $p_o - p_o^d$ (not controlled: an offset stays)')
    a_pe.set_ylabel('position error [mm]')


def _velocity_panels(a_vel, a_err, series: dict, axes_idx: list, d0) -> None:
    """Ground-truth object velocity against the first arm's applied desired velocity, aligned by stamp."""
    t_v, v_o = series['object_velocity']
    if d0 is not None and len(t_v):
        iv, idg = _stamp_index(t_v, d0['t'])
        for c, k in enumerate(axes_idx):
            a_err.plot(t_v[iv], 1e3 * (v_o[iv, k] - d0['pdot_o_d'][idg, c]), lw=1, label=f'{AXIS[k]}')
            line, = a_vel.plot(t_v, 1e3 * v_o[:, k], lw=1.2, label=fr'$\dot p_{{o,{AXIS[k]}}}$ (plant)')
            a_vel.plot(d0['t'], 1e3 * d0['pdot_o_d'][:, c], '--', color=line.get_color(), lw=1,
                       label=fr'$\dot p_{{o,{AXIS[k]}}}^d$ (applied)')
        a_err.axhline(0.0, color='k', lw=0.6)
        a_err.legend(fontsize=8, loc='best')
        a_vel.legend(fontsize=8, loc='best', ncol=2)
    else:
        _no_data(a_err, 'object twist / diagnostics')
        _no_data(a_vel, 'object twist / diagnostics')
    a_vel.set_title('object velocity: plant vs desired (as applied by the slaves)')
    a_vel.set_ylabel('velocity [mm/s]')
    a_err.set_title(r'object velocity error $\dot p_o - \dot p_o^d$')
    a_err.set_ylabel('velocity error [mm/s]')


def _grasp_panels(a_g, a_c, a_n, series: dict, arms: list) -> None:
    """Contact force per arm against the desired one, and the grasp force error f~."""
    any_f = False
    for n, arm in enumerate(arms):
        s = series['arms'][arm]
        d = s['diag']
        if d is None:
            continue
        any_f = True
        line, = a_g.plot(d['t'], np.linalg.norm(d['f_d'], axis=1), _style(n), lw=1.5,
                         label=f'{arm}: $|f_d|$ desired')
        t_f, f = s['force']
        if len(t_f):
            a_g.plot(t_f, np.linalg.norm(f[:, s['task_axes']], axis=1), _style(n), lw=0.6, alpha=0.6,
                     color='0.35' if n == 0 else '0.6', label=f'{arm}: $|f_i|$ measured (noisy sensor)')
        ft = d['f_tilde']
        for c, k in enumerate(s['task_axes']):
            a_c.plot(d['t'], ft[:, c], _style(n), lw=0.8, color=f'C{c}', label=fr'{arm}: $\tilde f_{AXIS[k]}$')
        _noisy(a_n, d['t'], np.linalg.norm(ft, axis=1), n, fr'{arm}: $|\tilde f|$')
    if any_f:
        a_c.axhline(0.0, color='k', lw=0.6)
        for a in (a_g, a_c, a_n):
            a.legend(fontsize=8, loc='center right' if a is a_g else 'best', ncol=2 if a is not a_n else 1)
    else:
        for a in (a_g, a_c, a_n):
            _no_data(a, 'diagnostics')
    a_g.set_title('contact force per arm: desired and measured')
    a_g.set_ylabel('force [N]')
    a_c.set_title(r'grasp force error $\tilde f$ per arm (components)')
    a_n.set_title(r'grasp force error norm $|\tilde f|$ per arm')
    for a in (a_c, a_n):
        a.set_ylabel('force error [N]')


def plot_errors(path: Path, series: dict, scenario: Scenario) -> Path:
    arms = list(series['arms'])
    first = series['arms'][arms[0]] if arms else None
    d0 = first['diag'] if first else None
    axes_idx = list(first['task_axes']) if first else [0, 1]
    fig, ax = plt.subplots(4, 2, figsize=(12, 13))
    _position_panels(ax[0, 0], ax[0, 1], ax[1, 0], series, axes_idx, _desired_position(series, d0))
    _velocity_panels(ax[1, 1], ax[2, 0], series, axes_idx, d0)
    _grasp_panels(ax[2, 1], ax[3, 0], ax[3, 1], series, arms)
    for a in ax.ravel():
        if a is not ax[0, 1]:                # the path in the plane has no time axis
            a.set_xlabel('time [s]')
    return _finish(fig, _title(scenario, 'position, velocity and force errors (cf. Fig. 4.12)'), path)


# ----------------------------------------------------------------------------- (b) adaptation
def plot_adaptation(path: Path, series: dict, scenario: Scenario) -> Path:
    arms = list(series['arms'])
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    a_s, a_e, a_b, a_a = ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1]
    have = {'sigma': False, 'eps': False, 'b': False, 'a': False}
    for n, arm in enumerate(arms):
        d = series['arms'][arm]['diag']
        if d is None:
            continue
        t = d['t']
        if d['sigma'].shape[1]:
            _noisy(a_s, t, np.linalg.norm(d['sigma'], axis=1), n, arm)
            have['sigma'] = True
        eps = np.linalg.norm(d['eps'], axis=1)
        if np.any(eps > 0):
            _noisy(a_e, t, eps, n, arm, log=True)
            have['eps'] = True
        b_true = np.asarray(series['arms'][arm].get('b_true', []), dtype=float)
        if d['b_hat'].shape[1] and b_true.size == d['b_hat'].shape[1]:
            err = d['b_hat'] - b_true
            for c in range(err.shape[1]):
                a_b.plot(t, 1e3 * err[:, c], _style(n), lw=1, color=f'C{c}',
                         label=fr'{arm}: $\hat b_{c + 1} - b_{c + 1}$ ($b_{c + 1}$ = {b_true[c]:.3g} m)')
            have['b'] = True
        a_hat = d['a_hat']
        if a_hat.shape[1]:
            a0 = np.linalg.norm(a_hat[0])
            rel = np.linalg.norm(a_hat - a_hat[0], axis=1) / (a0 if a0 > 0 else 1.0)
            a_a.plot(t, 100.0 * rel, _style(n), lw=1, label=fr'{arm} ($|\hat a(0)|$ = {a0:.3g})')
            have['a'] = True
    k_err = scenario.controller.nominal_error.kinematic * 100
    a_s.set_title(r'tracking error $|\sigma| = |\dot q - \dot q_r|$ per arm')
    a_s.set_ylabel(r'$|\sigma|$ [rad/s]')
    a_e.set_title(r'prediction error $|\varepsilon| = |p - \hat Z \hat b|$ per arm (log scale)')
    a_e.set_ylabel(r'$|\varepsilon|$ [m]')
    start = f'nominal {abs(k_err):.0f} % {"high" if k_err > 0 else "low"} at t = 0' if k_err else 'nominal exact'
    a_b.set_title(fr'kinematic parameter error $\hat b - b$ ({start})')
    a_b.set_ylabel('parameter error [mm]')
    a_b.axhline(0.0, color='k', lw=0.6)
    a_a.set_title(r'dynamic estimate: relative change $|\hat a - \hat a(0)|\,/\,|\hat a(0)|$')
    a_a.set_ylabel('relative change [%]')
    for key, a in (('sigma', a_s), ('eps', a_e), ('b', a_b), ('a', a_a)):
        a.set_xlabel('time [s]')
        if have[key]:
            a.legend(fontsize=8, loc='best', ncol=2 if key == 'b' else 1)
        else:
            _no_data(a, {'sigma': 'tracking error (velocity mode)', 'eps': 'prediction error',
                         'b': 'kinematic estimate', 'a': 'dynamic estimate (velocity mode)'}[key])
    return _finish(fig, _title(scenario, 'tracking and adaptation errors (cf. Fig. 4.13)'), path)


# ----------------------------------------------------------------------------- (c) energy
def _master_side(ms: np.ndarray, scenario: Scenario):
    """(t, penetration [m], f* along the plane normal [N]) from the master/state rows, or None."""
    if ms.size == 0 or (ms.shape[1] - 1) != 15:       # [t, p, v, f_cmd, f*, f_LC], 3 each
        return None
    master = scenario.master
    normal = np.asarray(master.plane_normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    point = np.asarray(master.plane_point, dtype=float)
    t, p, f_star = ms[:, 0], ms[:, 1:4], ms[:, 10:13]
    return t, np.maximum(0.0, (point - p) @ normal), f_star @ normal


def _tank_panels(a_lvl, a_cum, a_work, a_sat, series: dict, scenario: Scenario) -> None:
    """Tank levels, cumulative packets, metered work and the channel balance, saturation."""
    tm, ts = series['tank_master'], series['tank_slave']
    colors = {'master': 'C0', 'slave': 'C1'}
    tanks = scenario.tanks
    for arr, side in ((tm, 'master'), (ts, 'slave')):
        if arr.size == 0:
            continue
        t, c = arr[:, 0], colors[side]
        a_lvl.plot(t, arr[:, F['level_J']], color=c, label=f'$E_{side[0]}$ ({side} tank)')
        a_cum.plot(t, arr[:, F['sent_J']], '-', color=c, label=f'sent by {side}')
        a_cum.plot(t, arr[:, F['received_J']], '--', color=c, label=f'received by {side}')
        a_work.plot(t, arr[:, F['metered_J']], '-', color=c, label=f'work out ({side}, metered)')
        if np.any(arr[:, F['harvested_J']] != 0):
            a_work.plot(t, arr[:, F['harvested_J']], '--', color=c, label=f'harvested ({side}, level controller)')
        a_sat.plot(t, arr[:, F['scale']], color=c, lw=1,
                   label=f'{side} scale ({100 * np.mean(arr[:, F["saturated"]] > 0.5):.1f} % of ticks saturated)')
        sat = arr[:, F['saturated']] > 0.5
        if np.any(sat):
            a_sat.fill_between(t, 0, 1, where=sat, color=c, alpha=0.25, lw=0, step='mid',
                               transform=a_sat.get_xaxis_transform(), label=f'{side} saturated')
    desired = {s: getattr(tanks, s).desired_J for s in ('master', 'slave')}
    if desired['master'] == desired['slave']:
        a_lvl.axhline(desired['master'], color='k', lw=0.8, ls=':', label='desired level $H_d$')
    else:
        for s, hd in desired.items():
            a_lvl.axhline(hd, color=colors[s], lw=0.8, ls=':', label=f'$H_d$ ({s})')
    if tm.size and ts.size:
        # energy sent by one tank and not (yet) received by the other: in flight or lost
        im, i_s = _stamp_index(tm[:, 0], ts[:, 0])
        t = tm[im, 0]
        a_work.plot(t, tm[im, F['sent_J']] - ts[i_s, F['received_J']], ':', color='C2', lw=1.5,
                    label='channel m->s: sent - received (in flight or lost)')
        a_work.plot(t, ts[i_s, F['sent_J']] - tm[im, F['received_J']], ':', color='C3', lw=1.5,
                    label='channel s->m: sent - received (in flight or lost)')
    a_lvl.axhline(0.0, color='k', lw=0.6)
    a_lvl.set_title('tank levels')
    a_lvl.set_ylabel('energy [J]')
    a_cum.set_title('energy packets: cumulative sent and received (SETP)')
    a_cum.set_ylabel('energy [J]')
    a_work.axhline(0.0, color='k', lw=0.6)
    a_work.set_title('work out of each tank (metered, cumulative), channel balance')
    a_work.set_ylabel('energy [J]')
    a_sat.set_title('saturation: command scale, shaded = saturated')
    a_sat.set_ylabel('scale [-] (1 = unchanged)')
    for a in (a_lvl, a_cum, a_work, a_sat):
        if a.lines:
            a.legend(fontsize=8, loc='best', ncol=2 if a in (a_cum, a_lvl) else 1)
        else:
            _no_data(a, 'tank telemetry')


def _master_panels(a_fh, a_f, series: dict, scenario: Scenario, messages) -> None:
    """Master side: grasp force f_h (= plane stiffness x penetration) and the reflected force."""
    side = _master_side(series['master_state'], scenario)
    gf = messages(topics.channel_topic(topics.MASTER_TX, 'grasp_force'))
    rf = messages(topics.channel_topic(topics.MASTER_RX, 'reflected_force'))
    k_plane = scenario.master.plane_stiffness
    if gf:
        t_g, f_g = analysis.vector_series(gf, 'force')
        a_fh.plot(t_g, f_g[:, 0], color='C4', lw=1.5, label='$f_h$ sent to the slaves')
    if side is not None and k_plane > 0:
        a_fh.plot(side[0], k_plane * side[1], '--', color='k', lw=0.8,
                  label=f'{k_plane:g} N/m x penetration (master state)')
        a_fh.secondary_yaxis('right', functions=(lambda f: 1e3 * f / k_plane, lambda mm: mm * k_plane / 1e3)) \
            .set_ylabel('penetration [mm]')
    if a_fh.lines:
        a_fh.legend(fontsize=8, loc='lower right')
    else:
        _no_data(a_fh, 'grasp force / master state')
    a_fh.set_title('master: grasp force $f_h$ from the virtual-plane penetration')
    a_fh.set_ylabel('grasp force $f_h$ [N]')
    if rf:
        t_r, f_r = analysis.vector_series(rf, 'force')
        a_f.plot(t_r, f_r[:, 0], color='C0', lw=0.8, label='$f_e$ reflected (received from the slaves)')
    if side is not None:
        a_f.plot(side[0], side[2], '--', color='C3', lw=0.8, label='$f^*$ on the handle along $v_m$ (saturated)')
    if a_f.lines:
        a_f.legend(fontsize=8, loc='lower right')
    else:
        _no_data(a_f, 'reflected force')
    a_f.set_title('master: reflected force $f_e$ and handle force $f^*$')
    a_f.set_ylabel('force [N]')


def plot_energy(path: Path, series: dict, scenario: Scenario, messages) -> Path:
    fig, ax = plt.subplots(3, 2, figsize=(12, 10.5))
    _tank_panels(ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1], series, scenario)
    _master_panels(ax[2, 0], ax[2, 1], series, scenario, messages)
    for a in ax.ravel():
        a.set_xlabel('time [s]')
    return _finish(fig, _title(scenario, 'energy tanks, saturation and master forces'), path)


# ----------------------------------------------------------------------------- entry point
def plot_transport(out_dir, messages_or_recorder, scenario: Scenario, arms: list[str],
                   series: dict | None = None) -> list[Path]:
    """Write the three transport figures into ``out_dir``; returns their paths.

    ``messages_or_recorder``: a Recorder, or a callable ``messages(topic)``
    (e.g. :func:`coop_teleop_bringup.bagio.open_bag`). ``series`` may pass
    an already computed :func:`analysis.transport_series`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    messages = messages_of(messages_or_recorder)
    if series is None:
        series = analysis.transport_series(messages, scenario, list(arms))
    return [plot_errors(out / 'transport_errors.png', series, scenario),
            plot_adaptation(out / 'transport_adaptation.png', series, scenario),
            plot_energy(out / 'transport_energy.png', series, scenario, messages)]
