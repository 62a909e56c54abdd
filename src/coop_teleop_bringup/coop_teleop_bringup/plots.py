"""PNG figures of a run (matplotlib, headless Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from coop_teleop_description.scenario_model import Scenario  # noqa: E402
from coop_teleop_msgs import topics  # noqa: E402

from . import analysis  # noqa: E402

F = analysis.F


def _tank_axes(ax_level, ax_energy, tm, ts) -> None:
    for arr, name in ((tm, 'master'), (ts, 'slave')):
        if arr.size == 0:
            continue
        t = arr[:, 0]
        ax_level.plot(t, arr[:, F['level_J']], label=f'E_{name[0]} ({name})')
        ax_energy.plot(t, arr[:, F['sent_J']], label=f'sent by {name}')
        ax_energy.plot(t, arr[:, F['received_J']], '--', label=f'received by {name}')
        ax_energy.plot(t, arr[:, F['metered_J']], ':', label=f'work out ({name})')
    ax_level.set_ylabel('tank level [J]')
    ax_level.legend(loc='best', fontsize=8)
    ax_energy.set_ylabel('cumulative energy [J]')
    ax_energy.legend(loc='best', fontsize=7)


def plot_onedof(out: Path, series: dict, scenario: Scenario) -> list[Path]:
    t, q, dq, eff = series['slave_joints']
    ms = series['master_state']
    tf, f = series['slave_force']
    tm, ts = series['tank_master'], series['tank_slave']
    wall = scenario.plant.wall_position
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    ax = axes[0]
    ax.plot(ms[:, 0], ms[:, 1], label='p_m (master)')
    ax.plot(t, q[:, 0], label='p_s (slave)')
    ax.axhline(wall, color='k', lw=0.8, ls='--', label='wall p_ws')
    ax.set_ylabel('position [m]')
    ax.legend(loc='best', fontsize=8)
    ax = axes[1]
    ax.plot(tf, f[:, 0], label='f_e (sensor)')
    ax.plot(ms[:, 0], ms[:, 3], label='f_m requested (4.19a)')
    ax.plot(ms[:, 0], ms[:, 4], '--', label='f_m* saturated')
    ax.plot(ms[:, 0], ms[:, 5], ':', label='f_LC (2.14)')
    ax.plot(t, eff[:, 0], label='f_s* applied')
    ax.set_ylabel('force [N]')
    ax.legend(loc='best', fontsize=8)
    _tank_axes(axes[2], axes[3], tm, ts)
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(f'{scenario.scenario}: {scenario.description}', fontsize=10)
    fig.tight_layout()
    path = out / 'onedof.png'
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]


def plot_run(out: Path, recorder, scenario: Scenario, arms: list[str]) -> list[Path]:
    """Every figure of a run; ``recorder``: a Recorder or a callable ``messages(topic)`` (a bag)."""
    messages = recorder if callable(recorder) else recorder.messages
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if scenario.kind == 'onedof':
        series = {
            'slave_joints': analysis.joint_series(messages(topics.arm_topic('slave', 'joint_states'))),
            'slave_force': analysis.vector_series(messages(topics.arm_topic('slave', 'wrench')), 'force'),
            'master_state': analysis.array_series(messages(topics.MASTER_STATE)),
            'tank_master': analysis.array_series(messages(topics.tank_topic('master'))),
            'tank_slave': analysis.array_series(messages(topics.tank_topic('slave'))),
        }
        return plot_onedof(out, series, scenario)
    from .transport_plots import plot_transport
    return plot_transport(out, messages, scenario, arms)


def joint_traces_figure(t, q, qdot, title: str, path: Path, dashed_from: int = 10) -> None:
    """Joint velocities over joint positions of a kinematic experiment (the manner of the thesis's Fig. 4.6
    and 4.16): one trace per joint, from joint ``dashed_from`` on dashed (the colour cycle has ten)."""
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for i in range(q.shape[1]):
        style = '--' if i >= dashed_from else '-'
        ax[0].plot(t, qdot[:, i], style, label=f'q{i + 1}')
        ax[1].plot(t, q[:, i], style, label=f'q{i + 1}')
    for a, y in zip(ax, ('joint velocity [rad/s]', 'joint position [rad]')):
        a.set_ylabel(y)
        a.grid(True)
        a.legend(loc='upper right', ncol=5, fontsize='small')
    ax[1].set_xlabel('t [s]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
