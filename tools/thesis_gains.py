"""Table 4.2's gains as printed (scenario transport_thesis_gains), in the ROS-free loop.

Two tables and a figure (docs/deviations.md, "Gains"):

* the 4.1.4 criteria of 80 s runs at the scenario's step (0.5 ms) with 0, 50 and 200 ms
  of delay each way: velocity error over the last 20 s < 10 % of 0.1π/16 m/s and
  ≤ 1/5 of the first 5 s, grasp force error < 10 % of the 10 N grasp, ‖ε‖ < 1 mm, no
  contact ever released, max_created_J ≤ 1e-9;
* the step study: the same scenario (50 ms) at several dt_s over 20 s, its headline
  metrics (first 5 s, 15-20 s) and the sampled damper's margin dt·K_d / min eig M(q)
  along the run (coop_teleop_slave.sampling; unstable at 2).

The loop is floor.run_floor, which the graph equals bit for bit. Each run's numbers are
cached as JSON in the output folder, so a second call only draws::

    nice -n 10 python tools/thesis_gains.py --out runs/thesis_gains
    nice -n 10 python tools/thesis_gains.py --out runs/thesis_gains --dts 0.000125 --no-criteria

``--harness``: instead, the Theorem 2 harness (harness_kinematic) with Table 4.2's
Λ_k = Γ_k = 100 beside its Γ_k = 1, at several steps, and Γ_k = 100 with the object
squeezed at the grasp force from the start (f̃(0) = 0): whether the sampled V_k (3.27) is
non-increasing (the harness's storage check), the smallest singular value of the
estimated Jacobian Ĵ(q; b̂) along the run, how far b̂ went against the bound
√(2 Γ_k V_k(0)) that V_k puts on it, and ε; with ``--out`` also the figure
thesis_gains_harness.png (V_k and σ_min(Ĵ) along the run)::

    nice -n 10 python tools/thesis_gains.py --harness --out runs/thesis_gains
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

SCENARIO = 'transport_thesis_gains'
DESIRED_SPEED = 0.1 * np.pi / 16           # |pdot_o^d| of 4.1.4 [m/s]


def reference_velocity(out: dict, sc, t: np.ndarray) -> np.ndarray:
    """The master's object velocity as the slaves had it at ``t``: sent at the master's tick
    t - delay (the relay runs first in a tick, so a 0 s link delivers at the next tick)."""
    ms = np.asarray(out['master_state'])                  # t, p (3), v (3), ...
    dt = sc.dt_s
    lag = max(int(round(sc.channel.master_to_slave.delay_s / dt)), 1)
    k = np.round(t / dt).astype(int) - lag
    v = np.where((k >= 0)[:, None], ms[np.maximum(k, 0), 4:7], 0.0)
    return sc.operator.velocity_scale * v


def run_metrics(sc, windows: dict, margin_every_s: float = 0.01) -> dict:
    """One floor run: the headline metrics over each of ``windows`` (name: (from_s, to_s)) and the
    damper margin along the run."""
    from coop_teleop_bringup import analysis
    from coop_teleop_bringup.faults.common import recorded_floor
    from coop_teleop_slave.sampling import arm_dampers, damper_margin
    out = recorded_floor(sc)
    tr = out['truth']
    t = tr['t']
    axes = list(sc.arms[0].task_axes)
    verr = tr['v_o'][:, axes] - reference_velocity(out, sc, t)[:, axes]
    arms = list(out['diag'])
    td = out['diag'][arms[0]]['t']
    ferr = np.max([np.linalg.norm(out['diag'][a]['f_tilde'], axis=1) for a in arms], axis=0)
    eps = np.max([np.linalg.norm(out['diag'][a]['eps'], axis=1) for a in arms], axis=0)

    def rms(x, sel):
        return float(np.sqrt(np.mean(np.sum(np.atleast_2d(x[sel].T).T ** 2, axis=-1)))) if np.any(sel) else None

    res = {'dt_s': sc.dt_s, 'delay_s': sc.channel.master_to_slave.delay_s,
           'duration_s': sc.duration_s, 'windows': {k: list(w) for k, w in windows.items()},
           'wall_time_s': out['wall_time_s']}
    for name, (a, b) in windows.items():
        if name == 'first':                 # as analysis.transport_metrics: from the first controller step
            a, b = td[0], td[0] + (b - a)
        sel, seld = (t >= max(a, td[0])) & (t <= b), (td >= a) & (td <= b)
        res[name] = {'velocity_error_rms': rms(verr, sel), 'force_error_rms': rms(ferr, seld),
                     'eps_max': float(eps[seld].max()) if np.any(seld) else None}
    res['object_speed_max'] = float(np.linalg.norm(tr['v_o'][:, axes], axis=1).max())
    res['min_deformation_m'] = float(tr['dn'].min())
    res['released'] = bool(tr['released'] or tr['dn'].min() <= 0.0)
    res['max_created_J'] = analysis.passivity(out['tank_master'], out['tank_slave'])['max_created_J']
    res['rejected'] = out['rejected']
    every = max(int(round(margin_every_s / sc.dt_s)), 1)
    res['margin'] = {}
    for arm, (dyn, K_d) in arm_dampers(sc).items():
        j = np.asarray(out['joints'][arm])[::every]
        res['margin'][arm] = {'t': j[:, 0].tolist(),
                              'value': [damper_margin(dyn, K_d, q, sc.dt_s) for q in j[:, 1:1 + dyn.n]]}
    return res


def criteria(m: dict) -> list[tuple[str, str, bool]]:
    """(what, measured, passed) of the 80 s criteria."""
    f, late = m['first'], m['late']
    v_bound = 0.1 * DESIRED_SPEED
    return [
        ('velocity error RMS, last 20 s', f'{late["velocity_error_rms"] * 1e3:.2f} mm/s < {v_bound * 1e3:.2f}',
         late['velocity_error_rms'] < v_bound),
        ('… ≤ 1/5 of the first 5 s', f'{late["velocity_error_rms"] * 1e3:.2f} ≤ {f["velocity_error_rms"] * 1e3:.2f}/5',
         late['velocity_error_rms'] <= f['velocity_error_rms'] / 5),
        ('grasp force error RMS, last 20 s', f'{late["force_error_rms"]:.3f} N < 1 N', late['force_error_rms'] < 1.0),
        ('max ‖ε‖, last 20 s', f'{late["eps_max"] * 1e3:.3f} mm < 1 mm', late['eps_max'] < 1e-3),
        ('never released', f'min deformation {m["min_deformation_m"] * 1e3:.2f} mm', not m['released']),
        ('max_created_J', f'{m["max_created_J"]:.1e} ≤ 1e-9', m['max_created_J'] <= 1e-9),
    ]


def cached(out_dir: Path, dt: float, delay: float, duration: float, windows) -> dict:
    from coop_teleop_description.scenario import load_scenario
    path = out_dir / f'run_dt{dt:g}_delay{delay:g}_T{duration:g}.json'
    if path.exists():
        return json.loads(path.read_text())
    sc = load_scenario(SCENARIO, [f'dt_s={dt}', f'duration_s={duration}',
                                  f'channel.master_to_slave.delay_s={delay}',
                                  f'channel.slave_to_master.delay_s={delay}'])
    print(f'  running dt {dt * 1e3:g} ms, delay {delay * 1e3:g} ms, {duration:g} s ...', file=sys.stderr, flush=True)
    m = run_metrics(sc, windows)
    path.write_text(json.dumps(m) + '\n')
    return m


def figure(study: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    study = sorted(study, key=lambda m: m['dt_s'])
    dts = np.array([m['dt_s'] for m in study]) * 1e3
    fig, ax = plt.subplots(2, 2, figsize=(10, 7))

    def col(key, win):
        return np.array([np.nan if m[win][key] is None else m[win][key] for m in study])
    ax[0, 0].loglog(dts, col('velocity_error_rms', 'first') * 1e3, 'o-', label='first 5 s')
    ax[0, 0].loglog(dts, col('velocity_error_rms', 'late') * 1e3, 's-', label='15-20 s')
    ax[0, 0].axhline(0.1 * DESIRED_SPEED * 1e3, color='k', ls=':', label='10 % of |ṗ_o^d|')
    ax[0, 0].set(xlabel='dt [ms]', ylabel='object velocity error RMS [mm/s]')
    ax[0, 1].loglog(dts, col('force_error_rms', 'late'), 'o-', label='force error RMS 15-20 s [N]')
    ax[0, 1].loglog(dts, col('eps_max', 'late') * 1e3, 's-', label='max ‖ε‖ 15-20 s [mm]')
    ax[0, 1].set(xlabel='dt [ms]')
    ax[1, 0].semilogx(dts, [m['min_deformation_m'] * 1e3 for m in study], 'o-')
    ax[1, 0].axhline(0.0, color='k', ls=':')
    ax[1, 0].set(xlabel='dt [ms]', ylabel='min contact deformation [mm] (≤ 0: released)')
    for m in study:
        mr = m['margin']['right']
        ax[1, 1].plot(mr['t'], mr['value'], label=f'dt {m["dt_s"] * 1e3:g} ms')
    ax[1, 1].axhline(2.0, color='k', ls=':')
    ax[1, 1].set(xlabel='t [s]', ylabel='dt·K_d / min eig M(q), right arm')
    from matplotlib.ticker import NullFormatter
    for a in (ax[0, 0], ax[0, 1], ax[1, 0]):       # the steps themselves as the dt ticks
        a.set_xticks(dts, [f'{d:g}' for d in dts])
        a.xaxis.set_minor_formatter(NullFormatter())
    for a in ax.flat:
        a.grid(True, which='both', alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    fig.suptitle('transport_thesis_gains (Table 4.2 as printed), 50 ms delay: the step study')
    fig.tight_layout()
    fig.savefig(path, dpi=110)


PRINTED_LAMBDA_K = 100.0     # Table 4.2's Λ_k


def harness_cases(gammas) -> list[tuple[float, str | None]]:
    """(Γ_k, initial squeeze): each Γ_k with the scenario's 2 N squeeze (f̃(0) = 8 N), then the printed
    Λ_k with the object squeezed at the grasp force (f̃(0) = 0)."""
    return [(float(g), None) for g in gammas] + [(PRINTED_LAMBDA_K, 'grasp')]


def harness_run(base: dict, gamma_k: float, squeeze, dt: float, duration_s: float) -> dict:
    """harness_kinematic with Γ_k and, for ``squeeze='grasp'``, the initial squeeze equal to the grasp
    force (f̃(0) = 0), logged at every step; the row of :func:`harness_table` and its series."""
    import tempfile
    from coop_teleop_bringup.harness import run_harness
    from coop_teleop_description import load_arm
    sc = dict(base, dt_s=dt, duration_s=duration_s, log_every=1)
    sc['controller'] = dict(base['controller'], gains=dict(base['controller']['gains'], Gamma_k=gamma_k))
    if squeeze == 'grasp':
        sc['object'] = dict(base['object'], initial_squeeze_N=base['desired']['grasp_force_N'])
    with tempfile.TemporaryDirectory() as tmp:
        s = run_harness(sc, out_dir=tmp)
        with np.load(Path(tmp) / 'timeseries.npz') as ts:
            series = {k: ts[k] for k in ('t', 'V_k', 'jacobian_sigma_min', 'b_err')}
    vk = s['storage']['V_k']
    b_norms = [np.linalg.norm(load_arm(a['robot']).kinematic_parameters()) for a in base['arms']]
    return {'gamma_k': gamma_k, 'squeeze': squeeze, 'f_tilde0': max(s['initial']['f_tilde_norm']), 'dt_s': dt,
            'increases_rel': vk['sum_increases_rel'], 'end_rel': vk['V_end'] / vk['V0'], 'V0': vk['V0'],
            'released': s['contact_released'], 'sigma_min': min(s['jacobian_sigma_min']),
            'b_tilde_max': float((series['b_err'] * b_norms).max()),
            'radius': float(np.sqrt(2.0 * gamma_k * vk['V0'])),     # ½ b̃ᵀΓ_k⁻¹b̃ ≤ V_k ≤ V_k(0) bounds ‖b̃‖
            'eps_max': s['final']['eps_max'], 'b_rel_error': s['final']['b_rel_error'],
            'passed': s['checks']['storage_non_increasing']['pass'], 'series': series}


def harness_table(dts: list[float], duration_s: float, gammas=(1.0, PRINTED_LAMBDA_K),
                  out: Path | None = None) -> list[dict]:
    """harness_kinematic (Theorem 2) for each of :func:`harness_cases` at each dt over ``duration_s``: the
    storage check, the smallest singular value of Ĵ(q; b̂) along the run and how far b̂ went."""
    import yaml
    from coop_teleop_description import config_dir
    base = yaml.safe_load((config_dir() / 'scenarios' / 'harness_kinematic.yaml').read_text())
    print(f'## harness_kinematic (Theorem 2), {duration_s:g} s, every step logged\n')
    print('| Γ_k | ‖f̃(0)‖ [N] | dt [ms] | V_k increases / V_k(0) | V_k end / V_k(0) | min σ(Ĵ(q; b̂)) | '
          'max ‖b̃‖ [m] | √(2 Γ_k V_k(0)) [m] | max ‖ε‖ [mm] | b̂ error at the end (right, left) | released |')
    print('| --- ' * 11 + '|')
    rows = []
    cases = harness_cases(gammas)
    for g, squeeze in cases:
        for dt in dts:
            r = harness_run(base, g, squeeze, dt, duration_s)
            rows.append(r)
            print(f'| {g:g} | {r["f_tilde0"]:.1f} | {dt * 1e3:g} | {r["increases_rel"]:.2g}'
                  f'{"" if r["passed"] else " (fails)"} | {r["end_rel"]:.2g} | {r["sigma_min"]:.2g} | '
                  f'{r["b_tilde_max"]:.2g} | {r["radius"]:.2g} | {r["eps_max"] * 1e3:.3g} | '
                  f'{", ".join(f"{e * 100:.0f} %" for e in r["b_rel_error"])} | {r["released"]} |', flush=True)
    if out is not None:
        harness_figure(rows, cases, out / 'thesis_gains_harness.png')
        print(f'\nfigure: {out / "thesis_gains_harness.png"}')
    return rows


def harness_figure(rows: list[dict], cases, path: Path) -> None:
    """V_k / V_k(0) and min σ(Ĵ) over both arms along the run, each case at its largest and smallest dt."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for g, squeeze in cases:
        mine = sorted((r for r in rows if (r['gamma_k'], r['squeeze']) == (g, squeeze)), key=lambda r: r['dt_s'])
        for r in {id(x): x for x in (mine[-1], mine[0])}.values():
            ts = r['series']
            label = f'Γ_k {g:g}, ‖f̃(0)‖ {r["f_tilde0"]:.0f} N, dt {r["dt_s"] * 1e3:g} ms'
            line, = ax[0].semilogy(ts['t'], ts['V_k'] / ts['V_k'][0], lw=1, label=label)
            ax[1].semilogy(ts['t'], ts['jacobian_sigma_min'].min(axis=1), lw=1, color=line.get_color())
            up = np.flatnonzero(np.diff(ts['V_k']) > 1e-3 * ts['V_k'][0])
            ax[1].plot(ts['t'][up], ts['jacobian_sigma_min'][up].min(axis=1), '.', ms=4, color=line.get_color())
    ax[0].set(ylabel='V_k / V_k(0)  (3.27)')
    ax[1].set(xlabel='t [s]', ylabel='min σ(Ĵ(q; b̂)), both arms')
    for a in ax:
        a.grid(True, which='both', alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.suptitle('harness_kinematic (Theorem 2); dots: V_k rises by > 0.1 % of V_k(0) in one step')
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--out', help='folder for the cached runs and thesis_gains_dt.png (with --harness: '
                   'thesis_gains_harness.png)')
    p.add_argument('--dt', type=float, default=None, help='step of the criteria runs (default: the scenario\'s)')
    p.add_argument('--duration', type=float, default=80.0)
    p.add_argument('--delays', default='0,0.05,0.2')
    p.add_argument('--dts', default='0.001,0.0005,0.00025', help='steps of the study')
    p.add_argument('--study-s', type=float, default=20.0)
    p.add_argument('--no-criteria', action='store_true')
    p.add_argument('--harness', action='store_true', help='the Theorem 2 harness table instead')
    p.add_argument('--harness-dts', default='0.002,0.001,0.0005,0.00025,0.0001')
    p.add_argument('--harness-s', type=float, default=1.0)
    p.add_argument('--harness-gammas', default='1,100', help='Γ_k of the runs with the scenario\'s initial squeeze')
    args = p.parse_args(argv)
    if args.harness:
        out = Path(args.out) if args.out else None
        if out:
            out.mkdir(parents=True, exist_ok=True)
        harness_table([float(x) for x in args.harness_dts.split(',')], args.harness_s,
                      [float(x) for x in args.harness_gammas.split(',')], out)
        return 0
    from coop_teleop_description.scenario import load_scenario
    if not args.out:
        p.error('--out is required')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dt = args.dt or load_scenario(SCENARIO).dt_s
    ok = True
    if not args.no_criteria:
        print(f'## {SCENARIO}: {args.duration:g} s at dt {dt * 1e3:g} ms\n')
        print('| criterion | ' + ' | '.join(f'{float(d) * 1e3:g} ms delay' for d in args.delays.split(',')) + ' |')
        print('| --- |' + ' --- |' * len(args.delays.split(',')))
        # (the 15-20 s window makes the 50 ms run the study's point at this step too)
        windows = {'first': (0.0, 5.0), 'late': (args.duration - 20.0, args.duration),
                   'study': (args.study_s - 5.0, args.study_s)}
        runs = [cached(out, dt, float(d), args.duration, windows) for d in args.delays.split(',')]
        rows = [criteria(m) for m in runs]
        for i, (what, _, _) in enumerate(rows[0]):
            print(f'| {what} | ' + ' | '.join(f'{r[i][1]} {"PASS" if r[i][2] else "FAIL"}' for r in rows) + ' |')
            ok = ok and all(r[i][2] for r in rows)
        print('| object speed max | ' + ' | '.join(f'{m["object_speed_max"] * 1e3:.1f} mm/s' for m in runs) + ' |')
        print('| wall time | ' + ' | '.join(f'{m["wall_time_s"]:.0f} s' for m in runs) + ' |\n')
    print(f'## step study: 50 ms delay, {args.study_s:g} s\n')
    print('| dt [ms] | dt·K_d/min eig M (q0 / max) | min deformation [mm] | released | speed max [mm/s] |'
          ' v err RMS 0-5 s [mm/s] | v err RMS 15-20 s [mm/s] | f err RMS 15-20 s [N] | max ‖ε‖ 15-20 s [mm] |')
    print('| --- ' * 9 + '|')
    windows = {'first': (0.0, 5.0), 'late': (args.study_s - 5.0, args.study_s)}
    study = []
    for d in sorted({float(x) for x in args.dts.split(',')} | {float(f.name.split('_')[1][2:]) for f in
                                                                out.glob(f'run_dt*_delay0.05_T{args.study_s:g}.json')}):
        full = out / f'run_dt{d:g}_delay0.05_T{args.duration:g}.json'
        if full.exists():                   # a criteria run holds this step's 15-20 s window
            m = json.loads(full.read_text())
            m = dict(m, late=m['study'])
        else:
            m = cached(out, d, 0.05, args.study_s, windows)
        study.append(m)
        mv = m['margin']['right']['value']

        def f(x, s=1.0, p=2):
            return '–' if x is None else f'{x * s:.{p}f}'
        print(f'| {d * 1e3:g} | {mv[0]:.2f} / {max(mv):.2f} | {f(m["min_deformation_m"], 1e3)} | {m["released"]} | '
              f'{f(m["object_speed_max"], 1e3, 1)} | {f(m["first"]["velocity_error_rms"], 1e3)} | '
              f'{f(m["late"]["velocity_error_rms"], 1e3)} | {f(m["late"]["force_error_rms"], 1, 3)} | '
              f'{f(m["late"]["eps_max"], 1e3, 3)} |')
    figure(study, out / 'thesis_gains_dt.png')
    print(f'\nfigure: {out / "thesis_gains_dt.png"}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
