"""Morris elementary-effects screening (SALib) of the plausible box over the Table-I quantities.

A Morris design of `trajectories` one-at-a-time paths through the box's grid of `levels` levels gives
trajectories x (parameters + 1) points; each point is a sample of runs (`space_ti.sweep.points`), all of
them run as one resumable sweep. For every dataset and quantity (`space_ti.sweep.table1.QUANTITIES`),
mu* is the mean absolute change of the quantity when one parameter moves across its range (SALib's
elementary effect, per unit of the normalised range) and sigma the spread of those changes: a large mu*
says the quantity depends on the parameter, a large sigma that it does so through interactions or
non-linearly. A trajectory that has a point lacking the quantity is left out of that quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from space_ti.errors import SpaceError
from space_ti.io import atomic_path, save_figure, write_csv
from space_ti.sweep.bounds import Bound
from space_ti.sweep.table1 import QUANTITIES

OUTPUTS = ("sensitivity.md", "sensitivity.csv", "sensitivity.png", "sensitivity.pdf")


def _salib(part: str):
    import importlib

    try:
        return importlib.import_module(f"SALib.{part}.morris")
    except ImportError:
        raise SpaceError("sensitivity needs SALib: pip install 'space-ti[calib]'") from None


def problem(box: list[Bound]) -> dict:
    return {"num_vars": len(box), "names": [b.name for b in box], "bounds": [[b.lo, b.hi] for b in box]}


def design(box: list[Bound], trajectories: int, levels: int, seed: int) -> np.ndarray:
    """The Morris points, (trajectories * (len(box) + 1), len(box)), in the parameters' own units; values
    rounded to 12 significant digits so their run keys do not carry floating-point noise."""
    morris = _salib("sample")
    if levels < 2 or levels % 2:
        raise SpaceError(f"--levels {levels}: Morris needs an even number of levels, at least 2")
    x = morris.sample(problem(box), trajectories, num_levels=levels, seed=seed)
    for j, b in enumerate(box):
        x[:, j] = np.round(x[:, j]) if b.whole else [float(f"{v:.12g}") for v in x[:, j]]
    return x


def point_names(count: int) -> list[str]:
    return [f"morris-{i:04d}" for i in range(count)]


@dataclass(frozen=True)
class Effect:
    dataset: str
    quantity: str
    parameter: str
    mu_star: float
    sigma: float
    mu: float
    mu_star_conf: float
    trajectories: int


def analyse(box: list[Bound], x: np.ndarray, values: list[dict[str, dict[str, float]]], levels: int,
            seed: int) -> list[Effect]:
    """Effects per dataset and quantity from each point's `table1.quantities`."""
    morris = _salib("analyze")
    k = len(box)
    per = k + 1
    datasets = list(dict.fromkeys(ds for v in values for ds in v))
    effects = []
    for ds in datasets:
        for q, _ in QUANTITIES:
            y = np.array([v.get(ds, {}).get(q, math.nan) for v in values], dtype=np.float64)
            keep = [t for t in range(len(y) // per) if np.isfinite(y[t * per:(t + 1) * per]).all()]
            if not keep:
                continue
            rows = np.concatenate([np.arange(t * per, (t + 1) * per) for t in keep])
            res = morris.analyze(problem(box), x[rows], y[rows], num_levels=levels, seed=seed,
                                 print_to_console=False)
            for j, b in enumerate(box):
                effects.append(Effect(ds, q, b.name, float(res["mu_star"][j]), float(res["sigma"][j]),
                                      float(res["mu"][j]), float(res["mu_star_conf"][j]), len(keep)))
    return effects


def _g(v: float) -> str:
    return "--" if not math.isfinite(v) else f"{v:.3g}"


def markdown(box: list[Bound], effects: list[Effect], header: list[str]) -> str:
    from space_ti.sweep.bounds import table_lines

    labels = dict(QUANTITIES)
    lines = ["# Morris screening of the plausible box", "", *header, "", "## The box", "", *table_lines(box), ""]
    for ds in dict.fromkeys(e.dataset for e in effects):
        qs = [q for q, _ in QUANTITIES if any(e.dataset == ds and e.quantity == q for e in effects)]
        lines += [f"## {ds}: mu* (sigma) per parameter", ""]
        lines += ["| quantity | trajectories | " + " | ".join(f"`{b.name}`" for b in box) + " |",
                  "|---|---:|" + "---:|" * len(box)]
        for q in qs:
            by = {e.parameter: e for e in effects if e.dataset == ds and e.quantity == q}
            top = max(by.values(), key=lambda e: e.mu_star if math.isfinite(e.mu_star) else -1.0)
            cells = [(f"**{_g(by[b.name].mu_star)}** ({_g(by[b.name].sigma)})" if by[b.name] is top
                      else f"{_g(by[b.name].mu_star)} ({_g(by[b.name].sigma)})") for b in box]
            lines.append(f"| {labels[q]} | {top.trajectories} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["mu*: mean absolute elementary effect, the change of the quantity when the parameter moves across "
              "its whole range (the largest of a quantity in bold); sigma: the spread of those effects. "
              "Rates and ratios are log10 with rates floored at 0.0005, so 1 is a factor of 10.", ""]
    return "\n".join(lines)


def figure(box: list[Bound], effects: list[Effect]):
    """One heat map per dataset: parameters down, quantities across, colour mu* over the largest mu* of
    that quantity (which parameter matters most for it), the value of mu* written in the cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datasets = list(dict.fromkeys(e.dataset for e in effects)) or ["(no data)"]
    qs = [q for q, _ in QUANTITIES]
    fig, axes = plt.subplots(1, len(datasets), figsize=(1.0 + 5.6 * len(datasets), 0.38 * len(box) + 2.6),
                             squeeze=False)
    for ax, ds in zip(axes[0], datasets):
        m = np.full((len(box), len(qs)), np.nan)
        for e in effects:
            if e.dataset == ds:
                m[[b.name for b in box].index(e.parameter), qs.index(e.quantity)] = e.mu_star
        top = np.array([np.max(col[np.isfinite(col)], initial=0.0) for col in m.T])
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = m / np.where(top > 0, top, np.nan)
        ax.imshow(np.nan_to_num(rel, nan=0.0), cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
        for i in range(len(box)):
            for j in range(len(qs)):
                if math.isfinite(m[i, j]):
                    ax.text(j, i, f"{m[i, j]:.2g}", ha="center", va="center", fontsize=6,
                            color="black" if np.nan_to_num(rel[i, j]) > 0.6 else "white")
        ax.set_xticks(range(len(qs)), qs, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(box)), [b.name for b in box], fontsize=7)
        ax.set_title(f"{ds}: Morris mu* (colour: share of the quantity's largest)", fontsize=9)
    fig.tight_layout()
    return fig


def write_outputs(out_dir: Path, box: list[Bound], effects: list[Effect], header: list[str]) -> dict[str, Path]:
    paths = {name: out_dir / name for name in OUTPUTS}
    with atomic_path(paths["sensitivity.md"]) as tmp:
        tmp.write_text(markdown(box, effects, header), encoding="utf-8")
    write_csv(paths["sensitivity.csv"],
              [["dataset", "quantity", "parameter", "mu_star", "sigma", "mu", "mu_star_conf", "trajectories"]]
              + [[e.dataset, e.quantity, e.parameter, e.mu_star, e.sigma, e.mu, e.mu_star_conf, e.trajectories]
                 for e in effects])
    save_figure(figure(box, effects), paths["sensitivity.png"], paths["sensitivity.pdf"])
    return paths
