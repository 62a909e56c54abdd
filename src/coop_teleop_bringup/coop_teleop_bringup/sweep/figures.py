"""A sweep's figures (matplotlib, PNG): the Pareto scatter of the first two objectives, each
objective against each parameter, and for a 2-parameter grid a heat map of each objective."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .results import ConfigResult
from .spec import SweepSpec


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _axis_values(values: list) -> tuple[np.ndarray, list | None]:
    """Numbers as they are; anything else as its index among the distinct values (with labels)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    labels = list(dict.fromkeys(map(str, values)))
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def pareto_png(path: Path, spec: SweepSpec, results: list[ConfigResult], front: list[ConfigResult]) -> Path | None:
    if len(spec.objectives) < 2:
        return None
    plt = _pyplot()
    a, b = (o.label for o in spec.objectives[:2])
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ok = [r for r in results if r.status == 'ok']
    infeasible = [r for r in ok if not r.feasible]
    feasible = [r for r in ok if r.feasible]
    for group, style in ((infeasible, dict(c='0.7', marker='x', label='violates a constraint')),
                         (feasible, dict(c='tab:blue', marker='o', label='feasible'))):
        if group:
            ax.scatter([r.objectives[a] for r in group], [r.objectives[b] for r in group], s=18, **style)
    if front:
        pts = sorted((r.objectives[a], r.objectives[b]) for r in front)
        ax.plot(*zip(*pts), 'r-o', ms=5, label='Pareto front')
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.set_title(f'{Path(spec.source).name}: {len(ok)} configurations')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def objectives_png(path: Path, spec: SweepSpec, results: list[ConfigResult]) -> Path | None:
    """One panel per (objective, parameter): the aggregated objective of every configuration."""
    ok = [r for r in results if r.status == 'ok']
    if not ok:
        return None
    plt = _pyplot()
    params, objs = list(spec.parameters), spec.objectives
    fig, axes = plt.subplots(len(objs), len(params), figsize=(3.2 * len(params), 2.6 * len(objs)), squeeze=False)
    for i, obj in enumerate(objs):
        for j, key in enumerate(params):
            ax = axes[i][j]
            x, labels = _axis_values([r.parameters[key] for r in ok])
            ax.scatter(x, [r.objectives[obj.label] for r in ok], s=14,
                       c=['tab:blue' if r.feasible else '0.6' for r in ok])
            if labels:
                ax.set_xticks(range(len(labels)), labels, fontsize=7)
            elif spec.parameters[key].log:
                ax.set_xscale('log')
            ax.set_xlabel(key, fontsize=8)
            ax.set_ylabel(obj.label if j == 0 else '', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def heatmaps_png(out: Path, spec: SweepSpec, results: list[ConfigResult]) -> list[Path]:
    """For a 2-parameter grid: heatmap_<objective>.png (rows: the first parameter)."""
    if spec.strategy.name != 'grid' or len(spec.parameters) != 2:
        return []
    plt = _pyplot()
    (ka, pa), (kb, pb) = spec.parameters.items()
    ga, gb = pa.grid(), pb.grid()
    paths = []
    for n, obj in enumerate(spec.objectives):
        grid = np.full((len(ga), len(gb)), np.nan)
        for r in results:
            if r.status == 'ok':
                grid[ga.index(r.parameters[ka]), gb.index(r.parameters[kb])] = r.objectives[obj.label]
        fig, ax = plt.subplots(figsize=(5, 4))
        im = ax.imshow(grid, origin='lower', aspect='auto', cmap='viridis')
        ax.set_xticks(range(len(gb)), [f'{v:.3g}' if isinstance(v, float) else str(v) for v in gb], fontsize=7)
        ax.set_yticks(range(len(ga)), [f'{v:.3g}' if isinstance(v, float) else str(v) for v in ga], fontsize=7)
        ax.set_xlabel(kb, fontsize=8)
        ax.set_ylabel(ka, fontsize=8)
        fig.colorbar(im, ax=ax, label=obj.label)
        fig.tight_layout()
        path = out / f'heatmap_{n}.png'
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def write_figures(out: Path, spec: SweepSpec, results: list[ConfigResult], front: list[ConfigResult]) -> list[Path]:
    made = [pareto_png(out / 'pareto.png', spec, results, front),
            objectives_png(out / 'objectives_vs_parameters.png', spec, results)]
    return [p for p in made if p is not None] + heatmaps_png(out, spec, results)
