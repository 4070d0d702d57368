"""The paper's claims about Table I (its Results section), checked against a report's per-cell aggregates.

`check_claims(build(rows))` returns one `Claim` per claim: whether it holds (None when the data cannot
decide, e.g. a sweep without N = 64 or without one of the five methods) and, for every (dataset, N) it
looked at, the numbers that decided it. Where the paper's prose says more than its table, the table wins:
on the KTH floors lane is slightly safer than SPACE at a higher coverage time (the two are jointly
Pareto-optimal there), so claim 1 asks the floors only that no method dominate SPACE.

"The five" are the methods of Table I: frontier, MMPF, MinPos allocation, lane and SPACE; the random walk
is not among them. Comparisons with frontier use the report's paired numbers (`space_vs_frontier`), which
leave out pairs with a flagged run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from space_ti.errors import SpaceError

HOMES, FLOORS = "HouseExpo", "KTH"       # dataset labels of the paper presets
FIVE = ("frontier", "mmpf", "alloc", "lane", "space")
CONGESTED_N = 64                        # the paper's "congested sizes": N >= 64, where the gain is defined
GAIN_RANGE = (4.0, 17.1)                # Table I's gains: 4.0x (KTH, N = 256) to 17.1x (HouseExpo, N = 64)
P_MAX = 0.001
NO_MORE_SHARE = 0.90
DELTA_PCT = 2.0
SMALL_N = 16
MMPF_RANGE = (1.5, 5.0)                 # the prose: 2.1-5.0x on the homes, 1.5-1.8x on the floors
PATH_SPREAD = 0.05

TEXTS = {
    "1": f"On the {HOMES} homes SPACE has the lowest contact rate of the five methods at every N >= {CONGESTED_N}; "
         f"on the {FLOORS} floors no method is both faster (lower mean T_cov) and safer (lower mean contact "
         f"rate) than SPACE at N >= {CONGESTED_N}.",
    "2": f"SPACE's safety gain over frontier is {GAIN_RANGE[0]:.1f}x to {GAIN_RANGE[1]:.1f}x at every N >= "
         f"{CONGESTED_N}, each with paired t-test p < {P_MAX:g}.",
    "3": f"SPACE has no more contacts than frontier on at least {100 * NO_MORE_SHARE:.0f} % of the (map, seed) pairs "
         f"at every N >= {CONGESTED_N}, counting only pairs where either had a contact.",
    "4": f"SPACE's coverage time is within ±{DELTA_PCT:g} % of frontier's (Δ) at every N >= {CONGESTED_N}, and "
         f"SPACE is faster than frontier (Δ < 0) at N = {SMALL_N} on the {HOMES} homes.",
    "5": f"MMPF's contact rate is {MMPF_RANGE[0]:.1f}x to {MMPF_RANGE[1]:.1f}x SPACE's at every N >= {CONGESTED_N}.",
    "6": f"MinPos allocation and lane formation are safer than frontier (lower mean contact rate) at every "
         f"N >= {CONGESTED_N}.",
    "7": f"Path length per covered area is within {100 * PATH_SPREAD:.0f} % across the five methods "
         f"((max - min) / min) at every N.",
}


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    holds: bool | None
    checks: list[dict] = field(default_factory=list)   # {"dataset", "N", "holds", and the numbers}

    def as_dict(self) -> dict:
        return {"id": self.id, "text": self.text, "holds": self.holds, "checks": self.checks}


def verdict(checks: list[dict]) -> bool | None:
    """False if any check fails, else None if any cannot decide (or there is none), else True."""
    states = [c["holds"] for c in checks]
    if any(s is False for s in states):
        return False
    if not states or any(s is None for s in states):
        return None
    return True


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _rate(row: dict, m: str) -> float | None:
    c = row["methods"].get(m)
    v = c["contact_rate"]["mean"] if c else None
    return v if _finite(v) else None


def _mean(row: dict, m: str, key: str) -> float | None:
    c = row["methods"].get(m)
    v = c[key]["mean"] if c else None
    return v if _finite(v) else None


def _cmp(row: dict, key: str):
    v = (row.get("space_vs_frontier") or {}).get(key)
    return v if _finite(v) else None


def _dataset(doc: dict, name: str) -> dict | None:
    return next((ds for ds in doc["datasets"] if ds["dataset"] == name), None)


def _rows(ds: dict | None, name: str, wanted: str, keep) -> list[tuple[dict, dict | None]]:
    """(check stub, row) for the rows of `ds` whose N `keep` accepts; a stub that cannot decide when none."""
    rows = [r for r in ds["rows"] if keep(r["N"])] if ds else []
    if not rows:
        why = f"no {wanted} in the report" if ds else "not in the report"
        return [({"dataset": name, "N": None, "holds": None, "missing": why}, None)]
    return [({"dataset": name, "N": r["N"]}, r) for r in rows]


CONGESTED = (f"N >= {CONGESTED_N}", lambda n: n >= CONGESTED_N)


def _per_row(doc: dict, judge, datasets=None, sizes=CONGESTED) -> list[dict]:
    """judge(row) -> (holds, numbers) over the rows of each dataset (every dataset by default) whose N
    `sizes` = (description, predicate) accepts."""
    checks = []
    for name in datasets or [ds["dataset"] for ds in doc["datasets"]]:
        for stub, row in _rows(_dataset(doc, name), name, *sizes):
            if row is not None:
                holds, numbers = judge(row)
                stub = {**stub, "holds": holds, **numbers}
            checks.append(stub)
    return checks


def _five_rates(row: dict) -> dict | None:
    rates = {m: _rate(row, m) for m in FIVE}
    return None if any(v is None for v in rates.values()) else rates


def _lowest(row):
    rates = _five_rates(row)
    if rates is None:
        return None, {"contact_rate": {m: _rate(row, m) for m in FIVE}}
    return rates["space"] <= min(v for m, v in rates.items() if m != "space"), {"contact_rate": rates}


def _undominated(row):
    rates = _five_rates(row)
    times = {m: _mean(row, m, "t_cov") for m in FIVE}
    numbers = {"contact_rate": {m: _rate(row, m) for m in FIVE}, "t_cov": times}
    if rates is None or any(v is None for v in times.values()):
        return None, numbers
    dominating = [m for m in FIVE if m != "space" and times[m] < times["space"] and rates[m] < rates["space"]]
    return not dominating, {**numbers, "dominated_by": dominating}


def _gain(row):
    gain, p = _cmp(row, "gain"), _cmp(row, "p")
    if gain is None or p is None:
        return None, {"gain": gain, "p": p}
    return GAIN_RANGE[0] <= gain <= GAIN_RANGE[1] and p < P_MAX, {"gain": gain, "p": p}


def _no_more(row):
    share = _cmp(row, "no_more_contacts")
    numbers = {"no_more_contacts": share, "pairs_with_contact": _cmp(row, "pairs_with_contact")}
    return (None if share is None else share >= NO_MORE_SHARE), numbers


def _delta(row) -> tuple[float | None, dict]:
    """Δ, and the numbers a check shows: with its interval where the report has one, so a verdict on the
    point estimate can be read against what the pairs can tell."""
    delta, ci = _cmp(row, "delta_t_cov_pct"), _cmp(row, "delta_t_cov_ci95_pct")
    return delta, {"delta_t_cov_pct": delta, **({} if ci is None else {"delta_ci95": ci})}


def _delta_within(row):
    delta, numbers = _delta(row)
    return (None if delta is None else abs(delta) <= DELTA_PCT), numbers


def _faster(row):
    delta, numbers = _delta(row)
    return (None if delta is None else delta < 0), numbers


def _mmpf_ratio(row):
    mmpf, space = _rate(row, "mmpf"), _rate(row, "space")
    if mmpf is None or not space:
        return None, {"mmpf": mmpf, "space": space}
    ratio = mmpf / space
    return MMPF_RANGE[0] <= ratio <= MMPF_RANGE[1], {"mmpf": mmpf, "space": space, "ratio": ratio}


def _safer_than_frontier(row):
    rates = {m: _rate(row, m) for m in ("frontier", "alloc", "lane")}
    if any(v is None for v in rates.values()):
        return None, {"contact_rate": rates}
    return rates["alloc"] < rates["frontier"] and rates["lane"] < rates["frontier"], {"contact_rate": rates}


def _spread(values) -> float:
    return (max(values) - min(values)) / min(values)


def _path_spread(row):
    paths = {m: _mean(row, m, "path_per_area") for m in FIVE}
    if any(v is None for v in paths.values()) or min(paths.values()) <= 0:
        return None, {"path_per_area": paths}
    numbers = {"path_per_area": paths, "spread": _spread(paths.values())}
    # Path per covered area is N x T_cov x distance a robot moves in a tick / area: the two factors' spreads
    # say which makes the paths differ (a table without the distance has only the first).
    for key, name in (("t_cov", "t_cov_spread"), ("distance_per_tick", "distance_spread")):
        values = [_mean(row, m, key) if key in row["methods"][m] else None for m in FIVE]
        if all(v is not None and v > 0 for v in values):
            numbers[name] = _spread(values)
    return numbers["spread"] <= PATH_SPREAD, numbers


def check_claims(doc: dict, homes: str = HOMES, floors: str = FLOORS) -> list[Claim]:
    """The seven claims on a report document (`space_ti.sweep.report.build`). Claims 1 and 4 name the homes
    and floors datasets; the others hold for every dataset in the document."""
    checks = {
        "1": _per_row(doc, _lowest, [homes]) + _per_row(doc, _undominated, [floors]),
        "2": _per_row(doc, _gain),
        "3": _per_row(doc, _no_more),
        "4": _per_row(doc, _delta_within) + _per_row(doc, _faster, [homes], (f"N = {SMALL_N}", lambda n: n == SMALL_N)),
        "5": _per_row(doc, _mmpf_ratio),
        "6": _per_row(doc, _safer_than_frontier),
        "7": _per_row(doc, _path_spread, sizes=("swarm size", lambda n: True)),
    }
    return [Claim(cid, TEXTS[cid], verdict(c), c) for cid, c in checks.items()]


def _ratio(a, b) -> float | None:
    return a / b if _finite(a) and _finite(b) and b > 0 else None


def _over_lowest_other(chk: dict) -> float | None:
    rates = chk.get("contact_rate") or {}
    if "t_cov" in chk or any(not _finite(rates.get(m)) for m in FIVE):
        return None
    return _ratio(rates["space"], min(v for m, v in rates.items() if m != "space"))


def _worst_guided(chk: dict) -> float | None:
    rates = chk.get("contact_rate") or {}
    guided = [_ratio(rates.get(m), rates.get("frontier")) for m in ("alloc", "lane")]
    return None if None in guided else max(guided)


def _congested_delta(chk: dict) -> float | None:
    d = chk.get("delta_t_cov_pct")
    return abs(d) if _finite(d) and chk["N"] is not None and chk["N"] >= CONGESTED_N else None


@dataclass(frozen=True)
class Measure:
    """The number that decides a claim at one check, and how far outside the claim's range [lo, hi] it lies
    (as a log-ratio for ratios, else in its own unit): the worst check of a point says how near the point
    came to the claim, where the verdict says only that it missed."""
    what: str
    value: Callable[[dict], float | None]
    lo: float | None = None
    hi: float | None = None
    log: bool = True

    @property
    def needed(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"{self.lo:g} to {self.hi:g}"
        return f">= {self.lo:g}" if self.lo is not None else f"<= {self.hi:g}"

    def outside(self, v: float) -> float:
        """0 inside the range, else the distance to it."""
        if self.log and v <= 0:
            return 0.0 if self.lo is None else math.inf
        d = 0.0
        if self.lo is not None and v < self.lo:
            d = math.log(self.lo / v) if self.log else self.lo - v
        if self.hi is not None and v > self.hi:
            d = math.log(v / self.hi) if self.log else v - self.hi
        return d

    def worst(self, claim: Claim) -> float | None:
        """The value of the claim's check farthest outside the range (None if no check has one)."""
        values = [v for v in map(self.value, claim.checks) if v is not None]
        return max(values, key=self.outside) if values else None

    def miss(self, v: float) -> float:
        """By what factor `v` misses the range, as a natural log (0 inside): ln 2 is twice the bound or half
        of it, in every measure's unit alike, so the misses of different claims add up. At most MISS_CAP."""
        if self.lo is not None and v < self.lo:
            return min(MISS_CAP, math.log(self.lo / v)) if v > 0 else MISS_CAP
        if self.hi is not None and v > self.hi:
            return min(MISS_CAP, math.log(v / self.hi)) if self.hi > 0 else MISS_CAP
        return 0.0


MISS_CAP = math.log(1000.0)   # a claim missed by more than 1000x, or undecidable by its number, counts this


def _number(key: str):
    return lambda chk: chk.get(key) if _finite(chk.get(key)) else None


MEASURES = {
    "1": Measure(f"SPACE's contact rate over the lowest other method's, {HOMES}", _over_lowest_other, hi=1.0),
    "2": Measure("SPACE's gain over frontier", _number("gain"), *GAIN_RANGE),
    "3": Measure("share of pairs where SPACE had no more contacts", _number("no_more_contacts"), lo=NO_MORE_SHARE,
                 log=False),
    "4": Measure(f"|Δ| at N >= {CONGESTED_N}, %", _congested_delta, hi=DELTA_PCT, log=False),
    "5": Measure("MMPF's contact rate over SPACE's", _number("ratio"), *MMPF_RANGE),
    "6": Measure("the higher of MinPos's and lane's contact rate over frontier's", _worst_guided, hi=1.0),
    "7": Measure("spread of path length per covered area", _number("spread"), hi=PATH_SPREAD, log=False),
}


ALL_CLAIMS = tuple(TEXTS)


@dataclass(frozen=True)
class ClaimsMiss:
    """How far a point's claims are from holding together: the mean over the claims `over` (by default all
    seven) of the squared miss of each claim's deciding number, worst over its checks (`Measure.miss`). A claim
    that holds misses 0; one whose number is in range but fails by a part its number leaves out (claim 2's p,
    claim 4 at N = 16, claim 1 on the floors) misses 0 too, and the verdicts (`holds`) say so; one that fails
    or cannot be decided with no number to measure misses MISS_CAP. `misses` and `holds` keep every claim."""
    value: float
    misses: dict[str, float]
    holds: dict[str, bool | None]
    over: tuple[str, ...] = ALL_CLAIMS

    @property
    def rms(self) -> float:
        return math.sqrt(self.value)

    @property
    def holding(self) -> list[str]:
        return [cid for cid, h in self.holds.items() if h]

    @property
    def name(self) -> str:
        """'claims miss' over all seven claims, else which claims it is the miss of ('claim 7 miss')."""
        if self.over == ALL_CLAIMS:
            return "claims miss"
        return ("claims " if len(self.over) > 1 else "claim ") + ", ".join(self.over) + " miss"

    def text(self) -> str:
        return (f"{self.name} {self.value:.3f} (RMS {self.rms:.3f}; per claim "
                + ", ".join(f"({cid}) {m:.2f}" for cid, m in self.misses.items()) + ")")

    def as_dict(self) -> dict:
        return {"value": self.value, "rms": self.rms, "misses": self.misses}


def claim_ids(text: str) -> tuple[str, ...]:
    """The claims of a comma-separated list ('1,7'), in the claims' order; an unknown or repeated one is an
    error naming it."""
    ids = [t.strip() for t in text.split(",")]
    if "" in ids:
        raise SpaceError(f"claim list {text!r} has an empty entry")
    unknown = [i for i in ids if i not in TEXTS]
    if unknown:
        raise SpaceError(f"unknown claim {', '.join(unknown)} (the claims are {', '.join(TEXTS)})")
    if len(set(ids)) != len(ids):
        raise SpaceError(f"claim list {text!r} names a claim twice")
    return tuple(i for i in TEXTS if i in ids)


def claims_miss(claims: list[Claim], over: tuple[str, ...] | None = None) -> ClaimsMiss:
    misses = {}
    for c in claims:
        worst = MEASURES[c.id].worst(c)
        misses[c.id] = 0.0 if c.holds else MISS_CAP if worst is None else MEASURES[c.id].miss(worst)
    over = tuple(misses) if over is None else over
    return ClaimsMiss(sum(misses[cid] ** 2 for cid in over) / len(over), misses, {c.id: c.holds for c in claims},
                      over)


def _fmt(v) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} {_fmt(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(map(str, v)) + "]"
    if isinstance(v, float):
        return f"{v:.0f}" if abs(v) >= 1000 else f"{v:.3g}"
    return "--" if v is None else str(v)


STATE = {True: "holds", False: "FAILS", None: "undecided"}


def claim_lines(claims: list[Claim | dict]) -> list[str]:
    """Plain text, one line per claim and one per check under it."""
    lines = []
    for c in claims:
        c = c.as_dict() if isinstance(c, Claim) else c
        lines.append(f"({c['id']}) {STATE[c['holds']]}: {c['text']}")
        for chk in c["checks"]:
            numbers = ", ".join(v if k == "missing" else f"{k} {_fmt(v)}" for k, v in chk.items()
                                if k not in ("dataset", "N", "holds"))
            where = chk["dataset"] if chk["N"] is None else f"{chk['dataset']} N={chk['N']}"
            lines.append(f"    {where}: {STATE[chk['holds']]}; {numbers}")
    return lines
