"""Where the paper's claims hold: the claims check (`space_ti.sweep.claims.check_claims`) on every parameter
point of sensitivity and calibration databases, the share of points where each claim holds, and along which
parameters it breaks.

A point is one Morris point or one calibration trial whose runs are all stored, each configuration once
(test-half evaluations are left out: other maps). A claim the point's runs cannot decide (undecided) does
not count. Beside the share, each claim's deciding number (`space_ti.sweep.claims.MEASURES`), worst over the
claim's checks at a point, is given for the point that came nearest to the claim and as its range over the
points: how far the box is from a claim that holds nowhere. "Breaks along" compares, for each parameter,
the share of points where the claim holds among those in the upper half of the parameter's range with the
share in the lower half: a difference near -1 says the claim holds at low values only, near
+1 at high values only, near 0 that this parameter does not decide it. A second figure sets each point's
worst coverage-time check (claim 4) against its worst safety checks (claims 2 and 5), and its worst path
spread (claim 7) against claim 2's: the trade-offs that decide whether the claims can hold together.

Given the paper's Table I, each point is also scored against it as the calibration scores a trial (RMS
log-ratio over the cells its sample has), with each dataset's rate factor (`table1.rate_bias`: the geometric
mean over the congested contact-rate cells of simulated over paper) and the least RMS those factors allow
(`table1.bias_bound`): the third figure sets the two datasets' factors against each other, with the square
where both are within 2x.

Claim 7's spread of path per covered area is split at every point into its two factors (path per covered area
is N x T_cov x the distance a robot moves in a tick / area): the spread of the five methods' coverage times
and that of their distances a tick, with the method of the longest path, per dataset and N.

Claim 4 asks SPACE to be faster than frontier at N = 16 on the homes, where Table I has it 38 % faster. How far
each method's coverage time falls from the sample's smallest swarm to each larger one, and Δ at the smallest,
are given over the points beside the paper's (its frontier coverage time is SPACE's over 1 + Δ/100).
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from space_ti.errors import SpaceError
from space_ti.io import atomic_path, save_figure, write_csv
from space_ti.sweep.bounds import BOUNDS
from space_ti.sweep.claims import MEASURES, PATH_SPREAD, TEXTS, check_claims
from space_ti.sweep.points import point_rows, stored_points
from space_ti.sweep.report import BASELINE, OURS, build
from space_ti.sweep.table1 import comparison

ROLES = ("morris", "trial")
OUTPUTS = ("claims_map.md", "claims_map.csv", "claims_map_nearest.csv", "claims_map_path.csv",
           "claims_map_coverage.csv", "claims_map.png", "claims_map.pdf", "claims_map_tradeoff.png",
           "claims_map_tradeoff.pdf")
# The trade-off figure's panels, (claim across, claim up): coverage time (4) against safety (2, 5), travel (7)
# against claim 2's gain.
TRADEOFF = (("4", "2"), ("4", "5"), ("7", "2"))
TABLE1_OUTPUTS = ("claims_map_table1.csv", "claims_map_table1.png", "claims_map_table1.pdf")
WITHIN = math.log(2.0)


@dataclass(frozen=True)
class PointClaims:
    source: str
    point: str
    params: dict[str, float]
    holds: dict[str, bool | None]    # claim id -> holds
    worst: dict[str, float | None] = field(default_factory=dict)   # claim id -> its measure's worst check
    table1: dict | None = None   # against the paper's Table I: {"rms", "bound", "bias": {dataset: mean log-ratio}}
    paths: tuple = ()            # claim 7's decided checks: {"dataset", "N", "spread", "t_cov_spread",
                                 # "distance_spread" (None where unknown), "longest": method}
    t_cov: tuple = ()            # (dataset, N, frontier's mean T_cov, SPACE's) where the point has both


def _path_check(check: dict) -> dict:
    paths = check["path_per_area"]
    return {"dataset": check["dataset"], "N": check["N"], "spread": check["spread"],
            "t_cov_spread": check.get("t_cov_spread"), "distance_spread": check.get("distance_spread"),
            "longest": max(paths, key=paths.get)}


def _coverage_times(report: dict) -> tuple:
    out = []
    for ds in report["datasets"]:
        for row in ds["rows"]:
            means = [row["methods"].get(m, {}).get("t_cov", {}).get("mean") for m in (BASELINE, OURS)]
            if None not in means:
                out.append((ds["dataset"], row["N"], *means))
    return tuple(out)


def table1_score(rows: list[dict], paper: list) -> dict | None:
    """A point's Table I score, or None where a cell is undefined (a calibration trial there fails)."""
    try:
        scored = comparison(rows, paper)
    except SpaceError:
        return None
    return {"rms": scored["rms_log_ratio"], "bound": scored["bias_bound"],
            "bias": {ds: b["mean_log_ratio"] for ds, b in scored["rate_bias"].items()}}


def point_claims(db: str | Path, paper: list | None = None) -> tuple[list[PointClaims], int]:
    """The complete points of a database, each configuration once (a calibration trial killed while running
    is asked again as a new trial with the same parameters and runs), and how many points are not complete;
    with `paper` (Table I's cells), each point's Table I score too."""
    latest = {tuple(sorted(params.items())): (name, params) for name, _, params in stored_points(db, ROLES)}
    points = sorted(latest.values(), key=lambda point: point[0])
    runs = point_rows(db, [name for name, _ in points], complete=True)
    out, incomplete = [], 0
    for name, params in points:
        rows = runs[name]
        if not rows:
            incomplete += 1
            continue
        report = build(rows)
        claims = check_claims(report)
        path_checks = next(c.checks for c in claims if c.id == "7")
        out.append(PointClaims(str(db), name, params, {c.id: c.holds for c in claims},
                               {c.id: MEASURES[c.id].worst(c) for c in claims},
                               None if paper is None else table1_score(rows, paper),
                               tuple(_path_check(c) for c in path_checks if "spread" in c), _coverage_times(report)))
    return out, incomplete


def _span(points: list[PointClaims], name: str) -> tuple[float, float]:
    """The parameter's range: its row of the box, else what the points span."""
    row = next((b for b in BOUNDS if b.name == name), None)
    if row is not None:
        return row.lo, row.hi
    values = [p.params[name] for p in points]
    return min(values), max(values)


def _share(flags: list[bool]) -> float:
    return sum(flags) / len(flags) if flags else math.nan


@dataclass(frozen=True)
class ClaimSummary:
    source: str
    claim: str
    points: int                   # points with a decided verdict
    holds: float                  # their share where it holds
    along: dict[str, float]       # parameter -> share holding in the upper half minus the lower half
    halves: dict[str, tuple[int, int, int, int]]   # parameter -> (holds, points) in the lower, upper half
    nearest: tuple[float, str] | None = None       # the measure nearest the claim, and its point
    worst_range: tuple[float, float] | None = None  # the measure's range over the points


def summarise(points: list[PointClaims]) -> list[ClaimSummary]:
    out = []
    for source in dict.fromkeys(p.source for p in points):
        mine = [p for p in points if p.source == source]
        names = list(dict.fromkeys(n for p in mine for n in p.params))
        for cid in TEXTS:
            decided = [p for p in mine if p.holds.get(cid) is not None]
            along, halves = {}, {}
            for name in names:
                lo, hi = _span(mine, name)
                mid = (lo + hi) / 2
                low = [p.holds[cid] for p in decided if name in p.params and p.params[name] <= mid]
                high = [p.holds[cid] for p in decided if name in p.params and p.params[name] > mid]
                along[name] = _share(high) - _share(low)
                halves[name] = (sum(low), len(low), sum(high), len(high))
            measured = [(p.worst[cid], p.point) for p in mine if p.worst.get(cid) is not None]
            nearest = worst_range = None
            if measured:
                nearest = min(measured, key=lambda m: MEASURES[cid].outside(m[0]))
                worst_range = (min(v for v, _ in measured), max(v for v, _ in measured))
            out.append(ClaimSummary(source, cid, len(decided), _share([p.holds[cid] for p in decided]), along,
                                    halves, nearest, worst_range))
    return out


@dataclass(frozen=True)
class Table1Summary:
    source: str
    points: int                                  # points with a Table I score
    within: int                                  # of them, with an RMS log-ratio of at most ln 2
    nearest: tuple[float, str] | None            # the lowest RMS log-ratio and its point
    bound: tuple[float, str] | None              # the lowest bound the rate factors allow, and its point
    factors: dict[str, tuple[float, float]]      # dataset -> its rate factor's lowest and highest
    together: tuple[float, str] | None           # the least over points of the farthest dataset factor, its point
    both_within: int                             # points where every dataset's rate factor is within 2x


def _farthest(bias: dict[str, float]) -> float:
    return max(abs(m) for m in bias.values())


def table1_summary(points: list[PointClaims]) -> list[Table1Summary]:
    """Per database: how near its points came to Table I, and whether the datasets' rate factors can come
    within 2x together (a point where one dataset lacks the congested cells does not count for that)."""
    out = []
    for source in dict.fromkeys(p.source for p in points):
        scored = [p for p in points if p.source == source and p.table1 is not None]
        datasets = sorted({ds for p in scored for ds in p.table1["bias"]})
        full = [p for p in scored if datasets and set(p.table1["bias"]) == set(datasets)]
        factors = {ds: (math.exp(min(p.table1["bias"][ds] for p in full)),
                        math.exp(max(p.table1["bias"][ds] for p in full))) for ds in datasets if full}
        together = min(((math.exp(_farthest(p.table1["bias"])), p.point) for p in full), default=None)
        out.append(Table1Summary(
            source, len(scored), sum(p.table1["rms"] <= WITHIN for p in scored),
            min(((p.table1["rms"], p.point) for p in scored), default=None),
            min(((p.table1["bound"], p.point) for p in full), default=None), factors, together,
            sum(_farthest(p.table1["bias"]) <= WITHIN for p in full)))
    return out


def table1_markdown(summaries: list[Table1Summary], labels: dict[str, str]) -> str:
    def at(pair, fmt):
        return "--" if pair is None else f"{pair[0]:{fmt}} at {pair[1]}"

    lines = ["# Where Table I's cells come within 2x", "",
             "| points | RMS log-ratio <= ln 2 | lowest RMS log-ratio | lowest bound from the rate factors | "
             "rate factor, lowest to highest | farthest dataset's rate factor, at best | both factors within 2x |",
             "|---|---:|---|---|---|---|---:|"]
    for s in summaries:
        span = "; ".join(f"{ds} {lo:.3g} to {hi:.3g}" for ds, (lo, hi) in s.factors.items()) or "--"
        together = "--" if s.together is None else f"{s.together[0]:.3g}x off at {s.together[1]}"
        lines.append(f"| {labels[s.source]} | {s.within} of {s.points} | {at(s.nearest, '.2f')} | "
                     f"{at(s.bound, '.2f')} | {span} | {together} | {s.both_within} |")
    lines += ["", "Each point scored as the calibration scores a trial: the RMS log-ratio over the Table I cells of "
              "its sample (ln 2 = 0.69 is 'within 2x on average'). A dataset's rate factor is the geometric mean, "
              "over its contact-rate cells at the congested sizes, of simulated over paper; the mean square of a "
              "set of numbers is at least its mean's square, so those factors alone keep the RMS at or above the "
              "bound, whatever the other cells do. Farthest factor, at best: over the points with both datasets, "
              "the least of the larger of the two factors' distances from 1 (as a factor).", ""]
    return "\n".join(lines)


def table1_figure(points: list[PointClaims], labels: dict[str, str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    scored = [p for p in points if p.table1 is not None and len(p.table1["bias"]) == 2]
    datasets = sorted({ds for p in scored for ds in p.table1["bias"]})
    if len(datasets) != 2:
        ax.text(0.5, 0.5, "no point has the congested rates of two datasets", ha="center", va="center",
                transform=ax.transAxes, fontsize=8)
        ax.set_axis_off()
        return fig
    across, up = datasets[1], datasets[0]
    ax.add_patch(plt.Rectangle((0.5, 0.5), 1.5, 1.5, color="#cde5c4", alpha=0.7, zorder=0))
    for k, source in enumerate(dict.fromkeys(p.source for p in scored)):
        mine = [p for p in scored if p.source == source]
        ax.scatter([math.exp(p.table1["bias"][across]) for p in mine], [math.exp(p.table1["bias"][up]) for p in mine],
                   s=16, marker="os^D"[k % 4], alpha=0.8, label=labels.get(source, source), zorder=2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axhline(1.0, color="0.5", lw=0.6)
    ax.axvline(1.0, color="0.5", lw=0.6)
    ax.set_xlabel(f"{across}: congested contact rates over the paper's (geometric mean)", fontsize=8)
    ax.set_ylabel(f"{up}: congested contact rates over the paper's", fontsize=8)
    ax.set_title("each point's rate factors; both within 2x in the green square", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class PathSplit:
    source: str
    dataset: str
    N: int
    points: int
    within: int                               # points whose path spread is within claim 7's bound
    spread: tuple[float, str, float]          # the lowest path spread, its point, and the median
    t_cov: tuple[float, float] | None         # the coverage times' spread: lowest and median over the points
    distance: tuple[float, float] | None      # the spread of the distances a tick: lowest and median
    longest: dict[str, int]                   # method -> points where its path per covered area is the longest


def _low_median(values: list[float]) -> tuple[float, float] | None:
    return (min(values), statistics.median(values)) if values else None


def path_split(points: list[PointClaims]) -> list[PathSplit]:
    """Per source, dataset and N, claim 7's path spread over the points beside its two factors' spreads."""
    groups: dict[tuple, list[tuple[str, dict]]] = {}
    for p in points:
        for c in p.paths:
            groups.setdefault((p.source, c["dataset"], c["N"]), []).append((p.point, c))
    out = []
    for (source, dataset, n), checks in groups.items():
        lowest = min(checks, key=lambda pc: pc[1]["spread"])
        longest = Counter(c["longest"] for _, c in checks)
        out.append(PathSplit(source, dataset, n, len(checks), sum(c["spread"] <= PATH_SPREAD for _, c in checks),
                             (lowest[1]["spread"], lowest[0], statistics.median(c["spread"] for _, c in checks)),
                             _low_median([c["t_cov_spread"] for _, c in checks if c["t_cov_spread"] is not None]),
                             _low_median([c["distance_spread"] for _, c in checks
                                          if c["distance_spread"] is not None]),
                             dict(longest.most_common())))
    sources = list(dict.fromkeys(p.source for p in points))
    return sorted(out, key=lambda s: (sources.index(s.source), s.dataset, s.N))


def _per_source(title: str, intro: str, items: list, labels: dict[str, str], head: list[str], align: str,
                row) -> str:
    """A section of claims_map.md: its title and intro, then per source a table of `row(item)` lines under the
    column names `head`, aligned by `align` ('l' or 'r' a column)."""
    lines = [f"# {title}", "", intro, ""]
    for source in dict.fromkeys(item.source for item in items):
        lines += [f"## {labels[source]}", "", "| " + " | ".join(head) + " |",
                  "|" + "".join("---|" if a == "l" else "---:|" for a in align)]
        lines += [row(item) for item in items if item.source == source]
        lines.append("")
    return "\n".join(lines)


def path_markdown(splits: list[PathSplit], labels: dict[str, str]) -> str:
    def pct(pair):
        return "--" if pair is None else f"{100 * pair[0]:.1f} / {100 * pair[1]:.1f} %"

    def row(s: PathSplit) -> str:
        low, at, median = s.spread
        return (f"| {s.dataset} | {s.N} | {s.points} | {s.within} | {100 * low:.1f} % at {at} | {100 * median:.1f} % | "
                f"{pct(s.t_cov)} | {pct(s.distance)} | " + ", ".join(f"{m} {k}" for m, k in s.longest.items()) + " |")

    return _per_source(
        "Claim 7: what spreads the paths",
        "Path per covered area is N x T_cov x the distance a robot moves in a tick / area, so its spread over the five "
        "methods comes from their coverage times, their distances a tick, or both. Per dataset and N, over the points: "
        "how many keep the path spread within claim 7's bound, the lowest path spread (at which point) and the median, "
        "each factor's spread (lowest / median), and how often each method has the longest path.",
        splits, labels, ["dataset", "N", "points", "path spread within bound", "lowest path spread", "median",
                         "T_cov spread", "distance a tick spread", "longest path"], "lrrrlrrrl", row)


@dataclass(frozen=True)
class CoverageFall:
    source: str
    dataset: str
    small: int                                 # the smallest swarm of the points' sample
    N: int
    points: int
    frontier: tuple[float, float, float, str]  # T_cov(small) / T_cov(N): lowest, median, highest, the highest's point
    space: tuple[float, float, float, str]
    delta: tuple[float, float, float, str]     # Δ at the smallest swarm, %: lowest, median, highest, lowest's point
    paper: tuple[float, float, float] | None   # Table I's frontier and SPACE fall and its Δ at `small`


def _spread3(values: list[tuple[float, str]], at_lowest: bool = False) -> tuple[float, float, float, str]:
    ordered = sorted(values)
    return (ordered[0][0], statistics.median(v for v, _ in ordered), ordered[-1][0],
            ordered[0][1] if at_lowest else ordered[-1][1])


def paper_fall(paper: list, dataset: str, small: int, n: int) -> tuple[float, float, float] | None:
    """Table I's fall of frontier's and SPACE's coverage time from `small` robots to `n`, and its Δ (%) at
    `small`; frontier's coverage time is SPACE's over 1 + Δ/100."""
    cell = {(c.robots, c.what): c.value for c in paper if c.dataset == dataset}
    try:
        space = {k: cell[(k, "t_cov")] for k in (small, n)}
        frontier = {k: space[k] / cell[(k, "delta")] for k in (small, n)}
    except KeyError:
        return None
    return frontier[small] / frontier[n], space[small] / space[n], 100 * (cell[(small, "delta")] - 1)


def coverage_fall(points: list[PointClaims], paper: list | None = None) -> list[CoverageFall]:
    """Per source and dataset, how far frontier's and SPACE's mean coverage times fall from the smallest
    swarm of each point to every larger one, and Δ at the smallest, over the points."""
    groups: dict[tuple, list[tuple[str, float, float, float]]] = {}
    for p in points:
        by_ds: dict[str, dict[int, tuple[float, float]]] = {}
        for ds, n, frontier, space in p.t_cov:
            by_ds.setdefault(ds, {})[n] = (frontier, space)
        for ds, times in by_ds.items():
            small = min(times)
            f0, s0 = times[small]
            for n, (f, s) in times.items():
                if n != small:
                    groups.setdefault((p.source, ds, small, n), []).append((p.point, f0 / f, s0 / s,
                                                                           100 * (s0 / f0 - 1)))
    out = []
    for (source, ds, small, n), rows in groups.items():
        out.append(CoverageFall(source, ds, small, n, len(rows), _spread3([(f, pt) for pt, f, _, _ in rows]),
                                _spread3([(s, pt) for pt, _, s, _ in rows]),
                                _spread3([(d, pt) for pt, _, _, d in rows], at_lowest=True),
                                None if paper is None else paper_fall(paper, ds, small, n)))
    sources = list(dict.fromkeys(p.source for p in points))
    return sorted(out, key=lambda c: (sources.index(c.source), c.dataset, c.small, c.N))


def coverage_markdown(falls: list[CoverageFall], labels: dict[str, str]) -> str:
    def span(t, fmt):
        return f"{t[0]:{fmt}} / {t[1]:{fmt}} / {t[2]:{fmt}}"

    def row(c: CoverageFall) -> str:
        paper = "--" if c.paper is None else f"{c.paper[0]:.2f}, {c.paper[1]:.2f}, {c.paper[2]:+.0f} %"
        return (f"| {c.dataset} | {c.small} | {c.N} | {c.points} | {span(c.frontier, '.2f')} | {c.frontier[3]} | "
                f"{span(c.space, '.2f')} | {span(c.delta, '+.1f')} % | {c.delta[3]} | {paper} |")

    return _per_source(
        "Claim 4 at small N: how coverage time falls as the swarm grows",
        "Per dataset, over the points: frontier's and SPACE's mean coverage time at the sample's smallest swarm over "
        "that at each larger N (lowest / median / highest, and the point of the highest), and Δ at the smallest "
        "swarm (SPACE's mean over frontier's, lowest / median / highest, and the point of the lowest), beside Table "
        "I's, whose frontier coverage time is SPACE's over 1 + Δ/100.",
        falls, labels, ["dataset", "from N", "to N", "points", "frontier's fall", "highest at", "SPACE's fall",
                        "Δ at the smallest N", "lowest at", "Table I: frontier's fall, SPACE's, Δ"],
        "lrrrllllll", row)


def _nearest(s: ClaimSummary) -> str:
    m = MEASURES[s.claim]
    if s.nearest is None:
        return "--"
    lo, hi = s.worst_range
    return f"{s.nearest[0]:.3g} at {s.nearest[1]} (all points {lo:.3g} to {hi:.3g}); needs {m.needed}"


def _breaks(s: ClaimSummary, top: int = 2) -> str:
    ranked = sorted(((abs(v), k, v) for k, v in s.along.items() if math.isfinite(v) and v != 0), reverse=True)
    if not ranked:
        return "--"
    parts = []
    for _, k, v in ranked[:top]:
        lo_holds, lo_n, hi_holds, hi_n = s.halves[k]
        parts.append(f"`{k}` ({v:+.2f}: lower half {lo_holds}/{lo_n}, upper half {hi_holds}/{hi_n})")
    return ", ".join(parts)


def markdown(summaries: list[ClaimSummary], labels: dict[str, str]) -> str:
    lines = ["# Where the paper's claims hold", ""]
    for source in dict.fromkeys(s.source for s in summaries):
        lines += [f"## {labels[source]}", "", "| claim | points decided | holds | nearest the claim | breaks along |",
                  "|---|---:|---:|---|---|"]
        for s in summaries:
            if s.source == source:
                share = "--" if not math.isfinite(s.holds) else f"{100 * s.holds:.0f} %"
                lines.append(f"| ({s.claim}) {TEXTS[s.claim]} | {s.points} | {share} | {_nearest(s)} | {_breaks(s)} |")
        lines.append("")
    lines += ["Nearest the claim: at each point the claim's deciding number, worst over the claim's checks (every "
              "dataset and N it looks at); the point whose number is nearest to what the claim needs, and the "
              "range over all points.", "",
              "Measures: " + "; ".join(f"({cid}) {m.what}" for cid, m in MEASURES.items()) + ".", "",
              "Breaks along: the parameters whose upper and lower halves of the range differ most in the share of "
              "points where the claim holds (upper minus lower), with the points holding / decided in each half.", ""]
    return "\n".join(lines)


def figure(summaries: list[ClaimSummary], labels: dict[str, str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    sources = list(dict.fromkeys(s.source for s in summaries)) or ["(no points)"]
    claims = list(TEXTS)
    fig, axes = plt.subplots(len(sources), 1, figsize=(9.0, 2.6 + 0.4 * len(claims) * len(sources)), squeeze=False)
    for ax, source in zip(axes[:, 0], sources):
        mine = [s for s in summaries if s.source == source]
        names = list(dict.fromkeys(k for s in mine for k in s.along))
        m = np.full((len(claims), len(names) + 1), np.nan)
        for s in mine:
            i = claims.index(s.claim)
            m[i, 0] = s.holds
            for j, k in enumerate(names):
                m[i, j + 1] = s.along[k]
        ax.imshow(np.nan_to_num(m, nan=0.0), cmap="RdBu", vmin=-1.0, vmax=1.0, aspect="auto")
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                text = "--" if not math.isfinite(m[i, j]) else (f"{100 * m[i, j]:.0f}%" if j == 0 else f"{m[i, j]:+.1f}")
                ax.text(j, i, text, ha="center", va="center", fontsize=6)
        ax.axvline(0.5, color="black", lw=1.0)
        ax.set_xticks(range(len(names) + 1), ["holds"] + names, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(claims)), [f"claim {c}" for c in claims], fontsize=7)
        ax.set_title(f"{labels.get(source, source)}: share of points where each claim holds; then, per parameter, "
                     "that share in the upper half of its range minus the lower half", fontsize=8)
    fig.tight_layout()
    return fig


def tradeoff(points: list[PointClaims], across: str, up: str) -> list[tuple[str, str, float, float, bool]]:
    """(source, point, claim `across`'s worst measure, claim `up`'s, both inside their ranges) for every point
    that has both: where the points lie against the box in which both claims hold."""
    x, y = MEASURES[across], MEASURES[up]
    return [(p.source, p.point, p.worst[across], p.worst[up],
             x.outside(p.worst[across]) == 0 and y.outside(p.worst[up]) == 0)
            for p in points if p.worst.get(across) is not None and p.worst.get(up) is not None]


def tradeoff_figure(points: list[PointClaims], labels: dict[str, str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sources = list(dict.fromkeys(p.source for p in points))
    fig, axes = plt.subplots(1, len(TRADEOFF), figsize=(4.5 * len(TRADEOFF), 4.0), squeeze=False)
    for ax, (across, up) in zip(axes[0], TRADEOFF):
        mx, my = MEASURES[across], MEASURES[up]
        ax.axvspan(mx.lo or 0.0, mx.hi, color="0.92", zorder=0)
        ax.axhspan(my.lo, my.hi, color="#cde5c4", alpha=0.6, zorder=0)
        for k, source in enumerate(sources):
            xy = [(x, y, both) for src, _, x, y, both in tradeoff(points, across, up) if src == source]
            ax.scatter([x for x, _, _ in xy], [y for _, y, _ in xy], s=[40 if b else 14 for _, _, b in xy],
                       marker="os^D"[k % 4], alpha=0.8, label=labels.get(source, source), zorder=2)
        ax.set_yscale("log")
        ax.set_xlabel(f"claim {across}: {mx.what} (needs {mx.needed})", fontsize=8)
        ax.set_ylabel(f"claim {up}: {my.what}\n(needs {my.needed})", fontsize=8)
        ax.set_title(f"each point's worst checks:\nclaims {across} and {up} both hold where the bands cross",
                     fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6, loc="best")
    fig.tight_layout()
    return fig


def write_outputs(out_dir: Path, summaries: list[ClaimSummary], labels: dict[str, str],
                  points: list[PointClaims], table1: list[Table1Summary] | None = None,
                  paper: list | None = None) -> dict[str, Path]:
    """The claims map's files; with `table1` (`table1_summary` of the same points) its section of the table
    and its own CSV and figure too; with `paper` (Table I's cells) its coverage-time falls beside the points'."""
    paths = {name: out_dir / name for name in OUTPUTS + (TABLE1_OUTPUTS if table1 is not None else ())}
    splits = path_split(points)
    falls = coverage_fall(points, paper)
    text = (markdown(summaries, labels) + ("" if table1 is None else "\n" + table1_markdown(table1, labels))
            + "\n" + path_markdown(splits, labels) + "\n" + coverage_markdown(falls, labels))
    with atomic_path(paths["claims_map.md"]) as tmp:
        tmp.write_text(text, encoding="utf-8")
    write_csv(paths["claims_map.csv"], [["source", "claim", "points_decided", "holds_share", "parameter",
                                         "upper_minus_lower"]]
              + [[s.source, s.claim, s.points, s.holds, k, v] for s in summaries for k, v in s.along.items()])
    write_csv(paths["claims_map_nearest.csv"], [["source", "claim", "measure", "needed", "nearest", "nearest_point",
                                                 "lowest", "highest"]]
              + [[s.source, s.claim, MEASURES[s.claim].what, MEASURES[s.claim].needed,
                  *(s.nearest or ("", "")), *(s.worst_range or ("", ""))] for s in summaries])
    write_csv(paths["claims_map_path.csv"], [["source", "dataset", "N", "points", "path_spread_within_bound",
                                              "lowest_path_spread", "lowest_point", "median_path_spread",
                                              "lowest_t_cov_spread", "median_t_cov_spread",
                                              "lowest_distance_spread", "median_distance_spread", "longest_path"]]
              + [[s.source, s.dataset, s.N, s.points, s.within, *s.spread, *(s.t_cov or ("", "")),
                  *(s.distance or ("", "")), " ".join(f"{m}:{k}" for m, k in s.longest.items())] for s in splits])
    write_csv(paths["claims_map_coverage.csv"],
              [["source", "dataset", "from_N", "to_N", "points",
                *(f"{who}_fall_{stat}" for who in ("frontier", "space") for stat in ("lowest", "median", "highest")),
                "frontier_fall_highest_point", "delta_pct_lowest", "delta_pct_median", "delta_pct_highest",
                "delta_pct_lowest_point", "paper_frontier_fall", "paper_space_fall", "paper_delta_pct"]]
              + [[c.source, c.dataset, c.small, c.N, c.points, *c.frontier[:3], *c.space[:3], c.frontier[3],
                  *c.delta, *(c.paper or ("", "", ""))] for c in falls])
    save_figure(figure(summaries, labels), paths["claims_map.png"], paths["claims_map.pdf"])
    save_figure(tradeoff_figure(points, labels), paths["claims_map_tradeoff.png"], paths["claims_map_tradeoff.pdf"])
    if table1 is not None:
        datasets = sorted({ds for p in points if p.table1 is not None for ds in p.table1["bias"]})
        write_csv(paths["claims_map_table1.csv"], [["source", "point", "rms_log_ratio", "bias_bound",
                                                    *(f"rate_factor_{ds}" for ds in datasets)]]
                  + [[p.source, p.point, p.table1["rms"], p.table1["bound"],
                      *(math.exp(p.table1["bias"][ds]) if ds in p.table1["bias"] else "" for ds in datasets)]
                     for p in points if p.table1 is not None])
        save_figure(table1_figure(points, labels), paths["claims_map_table1.png"], paths["claims_map_table1.pdf"])
    return paths
