"""The paper's Table I as data, the same cells from a sweep's runs, the calibration loss between them, and the
Table-I quantities that sensitivity screening reports.

Cells of one (dataset, N): the contact rate of each of the five methods, SPACE's mean coverage time and
its Δ against frontier. The loss is the mean over the cells both tables have of the squared natural
log-ratio, simulated over paper. Contact rates are floored at RATE_FLOOR first: Table I prints three
decimals, so its 0.000 stands for any rate below 0.0005, and a simulated rate under the floor matches it
exactly. Δ enters as the ratio of coverage times it stands for, 1 + Δ/100 (SPACE's mean T_cov over
frontier's), so a sign change is a log-ratio like any other. Only these published numbers enter the fit.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from space_ti.errors import SpaceError
from space_ti.sweep.points import FIVE
from space_ti.sweep.stats import summarize

RATE_FLOOR = 0.0005
RATIO_N = 256        # the swarm size of the sensitivity's ratios and Δ: the most congested of Table I
CONGESTED_N = 64     # from here up every contact rate of Table I is above the floor
SMALL_N = 16
PAPER_COLUMNS = ("dataset", "robots", *FIVE, "space_t_cov_ticks", "space_delta_t_cov_percent")


@dataclass(frozen=True)
class Cell:
    dataset: str
    robots: int
    what: str        # a method's name (its contact rate), "t_cov" or "delta"
    value: float     # a contact rate, ticks, or the coverage-time ratio 1 + Δ/100


def read_paper(path: str | Path) -> list[Cell]:
    """Table I from its CSV (`../shared/paper/table1.csv`)."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise SpaceError(f"{path}: cannot read the paper's Table I ({exc.strerror})") from None
    if not rows or set(PAPER_COLUMNS) - set(rows[0]):
        missing = sorted(set(PAPER_COLUMNS) - set(rows[0] if rows else {}))
        raise SpaceError(f"{path}: not the paper's Table I (missing column {missing[0]!r})")
    cells = []
    for i, r in enumerate(rows, start=2):
        try:
            ds, n = r["dataset"], int(r["robots"])
            cells += [Cell(ds, n, m, float(r[m])) for m in FIVE]
            cells.append(Cell(ds, n, "t_cov", float(r["space_t_cov_ticks"])))
            cells.append(Cell(ds, n, "delta", 1.0 + float(r["space_delta_t_cov_percent"]) / 100.0))
        except ValueError:
            raise SpaceError(f"{path}:{i}: not a number") from None
    return cells


def _mean(values) -> float:
    """The report's cell mean: over the finite values (a run's undefined rate is stored as null)."""
    return summarize(values).mean


def simulated_cells(rows: list[dict]) -> list[Cell]:
    """The Table I cells of a sweep's runs (database rows): means over each (dataset, N, method)'s maps and
    seeds, the report's Table I numbers; a censored run's coverage time counts as the ticks it ran, as in the
    report. Δ is the ratio of SPACE's and frontier's mean coverage times."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["dataset"], r["robots"], r["method"]), []).append(r)
    cells = []
    for (ds, n, m), runs in sorted(groups.items()):
        if m in FIVE:
            cells.append(Cell(ds, n, m, _mean([r["contact_rate"] for r in runs])))
    for (ds, n, m), runs in sorted(groups.items()):
        if m != "space":
            continue
        t_space = _mean([float(r["ticks"] if r["censored"] else r["t_cov"]) for r in runs])
        cells.append(Cell(ds, n, "t_cov", t_space))
        base = groups.get((ds, n, "frontier"))
        if base:
            t_base = _mean([float(r["ticks"] if r["censored"] else r["t_cov"]) for r in base])
            if t_base > 0:
                cells.append(Cell(ds, n, "delta", t_space / t_base))
    return cells


def log_ratio(cell: Cell, sim: float, paper: float) -> float:
    if cell.what in FIVE:
        sim, paper = max(sim, RATE_FLOOR), max(paper, RATE_FLOOR)
    return math.log(sim / paper)


@dataclass(frozen=True)
class Loss:
    value: float                               # mean squared log-ratio over the matched cells
    terms: list[tuple[Cell, float, float]]     # (paper cell, simulated value, log-ratio)

    @property
    def rms(self) -> float:
        """Root mean square log-ratio: ln 2 is 'within 2x on average'."""
        return math.sqrt(self.value)


def loss(rows: list[dict], paper: list[Cell]) -> Loss:
    """The calibration loss of a sweep's runs against Table I, over the cells both have. A cell the runs
    leave undefined (a rate of runs that all ended in their start-up window) is an error: a loss that
    skipped it would reward parameters that make cells vanish."""
    sim = {(c.dataset, c.robots, c.what): c.value for c in simulated_cells(rows)}
    terms = []
    for cell in paper:
        value = sim.get((cell.dataset, cell.robots, cell.what))
        if value is None:
            continue
        if not math.isfinite(value):
            raise SpaceError(f"{cell.dataset} N={cell.robots} {cell.what}: undefined in the runs")
        terms.append((cell, value, log_ratio(cell, value, cell.value)))
    if not terms:
        raise SpaceError("the runs have no cell of the paper's Table I (datasets "
                         f"{', '.join(sorted({c.dataset for c in paper}))}, the five methods)")
    return Loss(sum(t[2] ** 2 for t in terms) / len(terms), terms)


def rate_bias(terms: list[tuple[Cell, float, float]]) -> dict[str, tuple[float, int]]:
    """{dataset: (mean log-ratio of its contact-rate cells at N >= CONGESTED_N, how many)}: the geometric-mean
    factor by which a dataset's congested rates sit above (> 0) or below the paper's. Every method and size
    moves with the shared parameters, so this factor is what a shared set must bring to 1 in both datasets at
    once."""
    out: dict[str, list[float]] = {}
    for cell, _, lr in terms:
        if cell.what in FIVE and cell.robots >= CONGESTED_N:
            out.setdefault(cell.dataset, []).append(lr)
    return {ds: (sum(v) / len(v), len(v)) for ds, v in out.items()}


def bias_bound(terms: list[tuple[Cell, float, float]]) -> float:
    """The least RMS log-ratio the datasets' rate biases alone allow: a set of numbers' mean square is at least
    its mean's square, so each congested rate cell of a dataset with bias m adds at least m^2 to the sum,
    whatever the spread about m and whatever the other cells do."""
    return math.sqrt(sum(n * m * m for m, n in rate_bias(terms).values()) / len(terms)) if terms else math.nan


def comparison(rows: list[dict], paper: list[Cell]) -> dict:
    """Table I beside the paper's, cell by cell, scored by the calibration's loss: what `space-ti report`
    prints, so a reproduction and a calibration trial are judged by the same numbers."""
    result = loss(rows, paper)
    within = sum(abs(t[2]) <= math.log(2.0) for t in result.terms)
    return {"loss": result.value, "rms_log_ratio": result.rms, "cells": len(result.terms), "within_2x": within,
            "rate_floor": RATE_FLOOR, "congested_n": CONGESTED_N,
            "rate_bias": {ds: {"mean_log_ratio": m, "factor": math.exp(m), "cells": n}
                          for ds, (m, n) in rate_bias(result.terms).items()},
            "bias_bound": bias_bound(result.terms),
            "terms": [{"dataset": c.dataset, "N": c.robots, "what": c.what, "paper": c.value, "here": here,
                       "log_ratio": lr} for c, here, lr in result.terms]}


# ------------------------------------------------------------------------------------ sensitivity quantities
QUANTITIES = (
    ("frontier_64", "log10 frontier contact rate, N = 64"),
    ("frontier_256", f"log10 frontier contact rate, N = {RATIO_N}"),
    ("gain", f"log10 SPACE's gain (frontier / SPACE rate), N = {RATIO_N}"),
    ("mmpf_space", f"log10 MMPF / SPACE rate, N = {RATIO_N}"),
    ("frontier_minpos", f"log10 frontier / MinPos rate, N = {RATIO_N}"),
    ("frontier_lane", f"log10 frontier / lane rate, N = {RATIO_N}"),
    ("delta", f"Δ coverage time (%), SPACE against frontier, N = {RATIO_N}"),
    ("t_cov_16", f"SPACE coverage time (ticks), N = {SMALL_N}"),
)


def quantities(rows: list[dict]) -> dict[str, dict[str, float]]:
    """{dataset: {quantity: value}} of one point's runs; NaN where the runs lack a cell. Rates are floored
    at RATE_FLOOR before the logarithm, as in the loss."""
    sim = {(c.dataset, c.robots, c.what): c.value for c in simulated_cells(rows)}
    out = {}
    for ds in dict.fromkeys(r["dataset"] for r in rows):
        def get(n, what):
            return sim.get((ds, n, what), math.nan)

        def lg(n, what):
            v = get(n, what)
            return math.log10(max(v, RATE_FLOOR)) if math.isfinite(v) else math.nan

        out[ds] = {
            "frontier_64": lg(64, "frontier"),
            "frontier_256": lg(RATIO_N, "frontier"),
            "gain": lg(RATIO_N, "frontier") - lg(RATIO_N, "space"),
            "mmpf_space": lg(RATIO_N, "mmpf") - lg(RATIO_N, "space"),
            "frontier_minpos": lg(RATIO_N, "frontier") - lg(RATIO_N, "alloc"),
            "frontier_lane": lg(RATIO_N, "frontier") - lg(RATIO_N, "lane"),
            "delta": 100.0 * (get(RATIO_N, "delta") - 1.0),
            "t_cov_16": get(SMALL_N, "t_cov"),
        }
    return out
