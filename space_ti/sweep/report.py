"""Table I and Fig. 1 of the paper from a results database, plus the same numbers as JSON.

Statistics are over every (map, seed) run of a (dataset, N, method) cell: mean and t-based 95 % CI.
SPACE is compared with `frontier` on pairs with the same map, seed and N (paired t-test and paired
Wilcoxon signed-rank test of the contact rates). A censored run did not reach the coverage target within
max_time; its coverage time enters as the ticks it ran, a lower bound. A flagged run reached the target
at placement or inside the start-up window, where no contact is counted: its contact rate says nothing,
so a pair with a flagged run is left out of the comparison (no win, no share of a gain).
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.io import atomic_path, write_json
from space_ti.sweep.claims import Claim, check_claims, claim_lines, claims_miss
from space_ti.sweep.stats import WILCOXON_ZERO_METHOD, paired_t_test, summarize, wilcoxon_signed_rank

METHOD_ORDER = ("frontier", "mmpf", "alloc", "lane", "space", "random")
LABELS = {"frontier": "Front.", "mmpf": "MMPF", "alloc": "MinP", "lane": "Lane", "space": "SPACE",
          "random": "Random"}
BASELINE, OURS = "frontier", "space"
OUTPUTS = ("table1.md", "table1.tex", "table1.csv", "anatomy.md", "anatomy.tex", "anatomy.csv", "results.json",
           "fig1.png", "fig1.pdf")


def _method_order(methods) -> list[str]:
    return [m for m in METHOD_ORDER if m in methods] + sorted(set(methods) - set(METHOD_ORDER))


def _t_cov(row: dict) -> float:
    return float(row["ticks"] if row["censored"] else row["t_cov"])


def _distance_per_tick(row: dict) -> float:
    """Metres a robot moved in a tick, over the run to T_cov: path per covered area is robots x T_cov x this
    / area, so the report can say which of the two makes the methods' paths differ."""
    ticks, path = _t_cov(row), row["path_length"]
    return path / (row["robots"] * ticks) if path is not None and ticks > 0 else math.nan


def as_readings(rows: list[dict], readings: list[str]) -> list[dict]:
    """The rows with each named reading (`alloc+density`) reported as its method (`alloc`), in Table I's
    column and the claims, and every other reading of that method, plain name included, left out."""
    from space_ti.methods import method_class

    chosen = {method_class(r).name: r for r in readings}
    if len(chosen) != len(readings):
        raise SpaceError(f"--readings {','.join(readings)}: one reading per method")
    out = []
    for row in rows:
        method = row["method"].partition("+")[0]
        if method not in chosen:
            out.append(row)
        elif row["method"] == chosen[method]:
            out.append({**row, "method": method})
    return out


def latest_runs(rows: list[dict]) -> tuple[list[dict], int]:
    """The rows with each run counted once, and how many were left out. A run's key holds the model code's
    fingerprint, so a database swept again after a model change holds the same (map, method, N, seed,
    parameters) under two keys; counting both would weigh those seeds twice in every mean and test. The
    newest is the current code's."""
    latest: dict[tuple, dict] = {}
    for r in rows:
        run = (r["dataset"], r["map_hash"], r["map_scale"], r["method"], r["robots"], r["seed"], r["config"])
        if run not in latest or r["finished_at"] > latest[run]["finished_at"]:
            latest[run] = r
    kept = {id(r) for r in latest.values()}
    return [r for r in rows if id(r) in kept], len(rows) - len(latest)


def _shared_config(stored: str) -> str:
    """A stored configuration without the readings of the methods: `lane+space` differs from `lane` by its
    lane_base, as a method differs from another, not as a parameter set does."""
    from space_ti.methods import method_names, readings

    keys = {f"{m}_base" for m in method_names() if readings(m)}
    return json.dumps({k: v for k, v in json.loads(stored).items() if k not in keys}, sort_keys=True)


def flagged(row: dict) -> bool:
    """Covered at placement (T_cov = 0) or inside the start-up window: no contact of the run was counted."""
    if row["censored"]:
        return False
    # Only the two parameters that define the window: a database may hold keys this version does not know.
    stored = json.loads(row["config"])
    startup = SimConfig(**{k: stored[k] for k in ("startup_window", "tick") if k in stored}).startup_ticks
    return row["t_cov"] <= startup


def _compare(base: list[dict], ours: list[dict]) -> dict:
    """SPACE against frontier on the (map, seed) pairs both have, neither run flagged."""
    b = {(r["map_hash"], r["seed"]): r for r in base}
    o = {(r["map_hash"], r["seed"]): r for r in ours}
    both = sorted(set(b) & set(o))
    pairs = [k for k in both if not (flagged(b[k]) or flagged(o[k]))]
    cr_b = [b[k]["contact_rate"] for k in pairs]
    cr_o = [o[k]["contact_rate"] for k in pairs]
    t_test = paired_t_test(cr_b, cr_o)
    signed_rank = wilcoxon_signed_rank(cr_b, cr_o)
    mean_b = summarize(cr_b).mean if pairs else math.nan
    mean_o = summarize(cr_o).mean if pairs else math.nan
    tb = summarize(_t_cov(b[k]) for k in pairs).mean if pairs else math.nan
    to = summarize(_t_cov(o[k]) for k in pairs).mean if pairs else math.nan
    # Δ's interval: the paired differences' t-interval over frontier's mean, which the pairs share.
    delta_ci = summarize(_t_cov(o[k]) - _t_cov(b[k]) for k in pairs).ci if pairs else math.nan
    contested = [k for k in pairs if b[k]["contacts"] or o[k]["contacts"]]
    return {
        "pairs": len(pairs),
        "flagged_pairs": len(both) - len(pairs),
        "gain": mean_b / mean_o if pairs and mean_o > 0 and mean_b > 0 else None,
        "t": t_test.statistic, "p": t_test.p,
        "wilcoxon_w": signed_rank.statistic, "wilcoxon_p": signed_rank.p, "wilcoxon_pairs": signed_rank.n,
        "pairs_with_contact": len(contested),
        "no_more_contacts": (sum(o[k]["contacts"] <= b[k]["contacts"] for k in contested) / len(contested))
                            if contested else None,
        "delta_t_cov_pct": 100.0 * (to - tb) / tb if pairs and tb > 0 else None,
        "delta_t_cov_ci95_pct": 100.0 * delta_ci / tb if pairs and tb > 0 and math.isfinite(delta_ci) else None,
    }


def build(rows: list[dict]) -> dict:
    """Every number of the report, as one JSON-ready document."""
    cells: dict = defaultdict(list)
    datasets: list[str] = []
    for r in rows:
        if r["dataset"] not in datasets:
            datasets.append(r["dataset"])
        cells[(r["dataset"], r["robots"], r["method"])].append(r)
    out = {"datasets": []}
    for ds in datasets:
        ds_rows = [r for r in rows if r["dataset"] == ds]
        methods = _method_order({r["method"] for r in ds_rows})
        entry = {"dataset": ds, "maps": sorted({r["map"] for r in ds_rows}), "seeds": sorted({r["seed"] for r in ds_rows}),
                 "methods": methods, "configurations": len({_shared_config(r["config"]) for r in ds_rows}), "rows": []}
        for n in sorted({r["robots"] for r in ds_rows}):
            row = {"N": n, "methods": {}}
            for m in methods:
                runs = cells.get((ds, n, m), [])
                if not runs:
                    continue
                row["methods"][m] = {
                    "runs": len(runs),
                    "censored": sum(bool(r["censored"]) for r in runs),
                    "flagged": sum(flagged(r) for r in runs),
                    "contact_rate": summarize(r["contact_rate"] for r in runs).as_dict(),
                    "wall_contact_rate": summarize(r["wall_contact_rate"] for r in runs).as_dict(),
                    "t_cov": summarize(_t_cov(r) for r in runs).as_dict(),
                    "path_per_area": summarize(r["path_per_area"] for r in runs).as_dict(),
                    "distance_per_tick": summarize(_distance_per_tick(r) for r in runs).as_dict(),
                    "contacts": summarize(r["contacts"] for r in runs).as_dict(),
                }
            base, ours = cells.get((ds, n, BASELINE)), cells.get((ds, n, OURS))
            row["space_vs_frontier"] = _compare(base, ours) if base and ours else None
            if row["methods"]:
                entry["rows"].append(row)
        out["datasets"].append(entry)
    return out


# ---------------------------------------------------------------------------------------------- formatting
def _num(x, digits: int = 3) -> str:
    return "--" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _p(p) -> str:
    if p is None or not math.isfinite(p):
        return "--"
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def _row_min(row: dict, methods: list[str]) -> float | None:
    means = [row["methods"][m]["contact_rate"]["mean"] for m in methods if m in row["methods"]]
    means = [v for v in means if math.isfinite(v)]
    return min(means) if means else None


def _cells(row: dict, methods: list[str], bold, pm: str):
    lo = _row_min(row, methods)
    cells = []
    for m in methods:
        c = row["methods"].get(m)
        if c is None:
            cells.append("--")
            continue
        s = c["contact_rate"]
        text = f"{_num(s['mean'])}{pm}{_num(s['ci95'])}"
        cells.append(bold(text) if lo is not None and f"{s['mean']:.3f}" == f"{lo:.3f}" else text)
    return cells


def _space_cells(row: dict) -> list[str]:
    ours = row["methods"].get(OURS)
    cmp_ = row["space_vs_frontier"] or {}
    time = _num(ours["t_cov"]["mean"], 0) if ours else "--"
    delta, delta_ci = cmp_.get("delta_t_cov_pct"), cmp_.get("delta_t_cov_ci95_pct")
    gain = cmp_.get("gain")
    frac = cmp_.get("no_more_contacts")
    if delta is None:
        delta_text = "--"
    else:
        delta_text = f"{delta:+.1f}" + ("" if delta_ci is None else f" ± {delta_ci:.1f}") + "%"
    return [time, delta_text, "--" if gain is None else f"{gain:.1f}x",
            _p(cmp_.get("p")), _p(cmp_.get("wilcoxon_p")), "--" if frac is None else f"{100 * frac:.0f}%"]


def _share(row: dict, key: str) -> str:
    total = sum(c["runs"] for c in row["methods"].values())
    return f"{sum(c[key] for c in row['methods'].values())}/{total}"


def _notes() -> list[str]:
    return ["Contact rate: robot pairs within the contact clearance, per robot per 100 ticks, after the start-up "
             "window; mean ± 95 % t-interval half-width over maps and seeds; row minimum in bold.",
             "SPACE T_cov: mean ticks to the coverage target; Δ: its difference from frontier on the same "
             "(map, seed) pairs (negative is faster), ± the 95 % t-interval half-width of the paired differences "
             "over frontier's mean; gain: frontier contact rate / SPACE contact rate; "
             "p: two-sided paired t-test of the contact rates on those pairs; W p: two-sided paired Wilcoxon "
             "signed-rank test of the same pairs, pairs with equal rates dropped "
             f"(zero_method={WILCOXON_ZERO_METHOD!r}); "
             "≤: share of the pairs where either had a contact in which SPACE has no more contacts than frontier.",
             "Censored: runs that did not reach the coverage target within max_time; their T_cov counts as the "
             "ticks run, a lower bound, so means that include them understate the coverage time.",
             "Flagged: runs that reached the coverage target at placement or inside the start-up window, where "
             "no contact is counted; a (map, seed) pair with a flagged run is left out of Δ, gain, p, W p and ≤."]



def _method_means(ds: dict, key: str, scale: float) -> list[str]:
    """A table of each method's mean `key` (times `scale`) per N of the dataset."""
    methods = ds["methods"]
    lines = ["| N | " + " | ".join(LABELS.get(m, m) for m in methods) + " |", "|" + "---:|" * (len(methods) + 1)]
    for row in ds["rows"]:
        vals = [_num(scale * row["methods"][m][key]["mean"], 2) if m in row["methods"] else "--" for m in methods]
        lines.append(f"| {row['N']} | " + " | ".join(vals) + " |")
    return lines


def markdown(doc: dict) -> str:
    lines = ["# Table I: contact rate and SPACE's efficiency and safety", ""]
    if left_out_text(doc.get("left_out", {})):
        lines += [f"Not counted: {left_out_text(doc['left_out'])}.", ""]
    for ds in doc["datasets"]:
        methods = ds["methods"]
        lines += [f"## {ds['dataset']}: {counted(len(ds['maps']), 'map')}, {counted(len(ds['seeds']), 'seed')}", ""]
        if ds["configurations"] > 1:
            # A database can hold sweeps of several parameter sets; averaging across them would mislead.
            lines += [f"**Warning: these runs mix {ds['configurations']} different configurations.**", ""]
        head = ["N"] + [LABELS.get(m, m) for m in methods] + ["SPACE T_cov", "Δ", "gain", "p", "W p", "≤",
                                                              "censored", "flagged"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
        for row in ds["rows"]:
            cells = [str(row["N"])] + _cells(row, methods, lambda s: f"**{s}**", " ± ") + _space_cells(row)
            lines.append("| " + " | ".join(cells + [_share(row, "censored"), _share(row, "flagged")]) + " |")
        lines += ["", f"Path length per covered area (m/m²), {ds['dataset']}:", ""]
        lines += _method_means(ds, "path_per_area", 1.0)
        lines += ["", f"Distance a robot moves in a tick to T_cov (mm), {ds['dataset']}: path per covered area is N x "
                      "T_cov x this / area.", ""]
        lines += _method_means(ds, "distance_per_tick", 1000.0)
        lines.append("")
    lines += ["Notes:", ""] + [f"- {n}" for n in _notes()] + [""]
    if doc.get("paper"):
        lines += _paper_lines(doc["paper"])
    if doc.get("claims"):
        lines += ["## The paper's claims", ""]
        if doc.get("claims_miss"):
            miss = doc["claims_miss"]
            lines += [f"Claims miss {miss['value']:.3f} (RMS {miss['rms']:.3f}): the mean over the claims of the squared "
                      "log-factor by which each claim's deciding number misses its range (`calibrate --target "
                      "claims`); per claim " + ", ".join(f"({c}) {m:.2f}" for c, m in miss["misses"].items()) + ".", ""]
        for line in claim_lines(doc["claims"]):
            lines.append(f"  - {line.strip()}" if line.startswith(" ") else f"- {line}")
        lines.append("")
    return "\n".join(lines)


COMPARED_CELLS = ("frontier", "mmpf", "alloc", "lane", "space", "t_cov", "delta")


def _paper_value(what: str, value: float) -> str:
    if what == "t_cov":
        return f"{value:.0f}"
    if what == "delta":
        return f"{100.0 * (value - 1.0):+.0f}%"
    return _num(value)


def _paper_lines(paper: dict) -> list[str]:
    """Table I here against the paper's, cell by cell ("here / paper"), and the calibration's loss over them."""
    lines = ["## Against the paper's Table I", ""]
    if "error" in paper:
        return lines + [f"Not compared: {paper['error']}.", ""]
    by_cell = {(t["dataset"], t["N"], t["what"]): t for t in paper["terms"]}
    head = ["N"] + [LABELS[m] for m in COMPARED_CELLS[:5]] + ["SPACE T_cov", "Δ", "Front. T_cov"]
    for ds in dict.fromkeys(t["dataset"] for t in paper["terms"]):
        terms = [t for t in paper["terms"] if t["dataset"] == ds]
        rms = math.sqrt(sum(t["log_ratio"] ** 2 for t in terms) / len(terms))
        bias = paper["rate_bias"].get(ds)
        factor = "" if bias is None else (f"; contact rates at N >= {paper['congested_n']} {bias['factor']:.3g} times "
                                          f"the paper's as a geometric mean")
        lines += [f"{ds}, here / paper (RMS log-ratio {rms:.2f} over {counted(len(terms), 'cell')}{factor}):", "",
                  "| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
        for n in sorted({t["N"] for t in terms}):
            cells = [str(n)]
            for what in COMPARED_CELLS:
                t = by_cell.get((ds, n, what))
                cells.append("--" if t is None else
                             f"{_paper_value(what, t['here'])} / {_paper_value(what, t['paper'])}")
            t_cov, delta = by_cell.get((ds, n, "t_cov")), by_cell.get((ds, n, "delta"))
            cells.append("--" if t_cov is None or delta is None else
                         f"{t_cov['here'] / delta['here']:.0f} / {t_cov['paper'] / delta['paper']:.0f}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += [f"Both datasets: RMS log-ratio **{paper['rms_log_ratio']:.2f}** over {counted(paper['cells'], 'cell')} "
              f"(the calibration's loss, its square, {paper['loss']:.3f}; ln 2 = 0.69 is 'within 2x on average'); "
              f"{paper['within_2x']} of {paper['cells']} cells within 2x"
              + (f"; the datasets' rate factors alone keep it at or above {paper['bias_bound']:.2f}"
                 if paper["rate_bias"] else "") + f". Rates below {paper['rate_floor']} count "
              f"as {paper['rate_floor']} (Table I prints 0.000); Δ enters as the ratio of mean coverage times "
              f"over all runs, so it can differ slightly from the paired Δ above. Front. T_cov, not a cell of the "
              f"loss: frontier's mean coverage time, SPACE's over 1 + Δ/100 (the paper's from its Δ, which Table I "
              f"rounds to a percent, so within about 1 %). Source: {paper['source']}.", ""]
    return lines


def _tex_escape(s: str) -> str:
    return s.replace("\\", r"\textbackslash{}").replace("&", r"\&").replace("%", r"\%").replace("_", r"\_") \
        .replace("#", r"\#").replace("$", r"\$")


def latex(doc: dict) -> str:
    methods = _method_order({m for ds in doc["datasets"] for m in ds["methods"]})
    ncol = 1 + len(methods) + 6
    lines = [r"\begin{tabular}{@{}l" + "r" * (len(methods) + 6) + "@{}}", r"\toprule",
             rf"& \multicolumn{{{len(methods)}}}{{c}}{{Contact rate (lower safer)}} & "
             r"\multicolumn{6}{c}{SPACE eff.\ \& safety} \\",
             "$N$ & " + " & ".join(LABELS.get(m, m) for m in methods)
             + r" & Time & $\Delta$ & gain & $p$ & $p_W$ & $\le$ \\",
             r"\midrule"]
    for i, ds in enumerate(doc["datasets"]):
        if i:
            lines.append(r"\midrule")
        lines.append(rf"\multicolumn{{{ncol}}}{{@{{}}l}}{{\textit{{{_tex_escape(ds['dataset'])}: "
                     rf"{counted(len(ds['maps']), 'map')}, {counted(len(ds['seeds']), 'seed')}}}}}\\")
        for row in ds["rows"]:
            cells = [str(row["N"])] + _cells(row, methods, lambda s: rf"\textbf{{{s}}}", r" $\pm$ ")
            cells += [_tex_escape(c).replace("<", "$<$").replace("≤", r"$\le$").replace(" ± ", r" $\pm$ ")
                      for c in _space_cells(row)]
            lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", ""]
    lines += ["% " + _tex_escape(n) for n in _notes()]
    return "\n".join(lines) + "\n"


def csv_rows(doc: dict) -> list[list]:
    methods = _method_order({m for ds in doc["datasets"] for m in ds["methods"]})
    head = ["dataset", "N"]
    for m in methods:
        head += [f"{m}_contact_rate", f"{m}_contact_rate_ci95", f"{m}_t_cov", f"{m}_path_per_area", f"{m}_runs",
                 f"{m}_censored", f"{m}_flagged"]
    head += ["space_delta_t_cov_pct", "space_delta_t_cov_ci95_pct", "safety_gain", "p_value", "wilcoxon_p_value",
             "wilcoxon_pairs", "no_more_contacts_frac", "pairs_with_contact", "pairs", "flagged_pairs"]
    out = [head]
    for ds in doc["datasets"]:
        for row in ds["rows"]:
            line = [ds["dataset"], row["N"]]
            for m in methods:
                c = row["methods"].get(m)
                line += ([c["contact_rate"]["mean"], c["contact_rate"]["ci95"], c["t_cov"]["mean"],
                          c["path_per_area"]["mean"], c["runs"], c["censored"], c["flagged"]] if c else [""] * 7)
            cmp_ = row["space_vs_frontier"] or {}
            line += [cmp_.get(k, "") for k in ("delta_t_cov_pct", "delta_t_cov_ci95_pct", "gain", "p", "wilcoxon_p",
                                                "wilcoxon_pairs", "no_more_contacts", "pairs_with_contact", "pairs",
                                                "flagged_pairs")]
            out.append(["" if v is None else v for v in line])
    return out


def counted(n: int, noun: str) -> str:
    """`1 map`, `2 maps`."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"

def figure(doc: dict, png: Path, pdf: Path) -> None:
    import matplotlib.pyplot as plt

    fig = fig1(doc)
    for target in (png, pdf):
        with atomic_path(target) as tmp:
            fig.savefig(tmp, dpi=150)
    plt.close(fig)


def fig1(doc: dict):
    """Fig. 1: contact rate against coverage time, one panel per dataset, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(doc["datasets"]))
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.2), squeeze=False)
    colors = dict(zip(METHOD_ORDER, ("#d62728", "#ff7f0e", "#9467bd", "#2ca02c", "#1f77b4", "#7f7f7f")))
    for ax, ds in zip(axes[0], doc["datasets"]):
        for m in ds["methods"]:
            pts = [(row["N"], row["methods"][m]) for row in ds["rows"] if m in row["methods"]]
            x = [c["t_cov"]["mean"] for _, c in pts]
            y = [c["contact_rate"]["mean"] for _, c in pts]
            xe = [0.0 if not math.isfinite(c["t_cov"]["se"]) else c["t_cov"]["se"] for _, c in pts]
            ye = [0.0 if not math.isfinite(c["contact_rate"]["se"]) else c["contact_rate"]["se"] for _, c in pts]
            ax.errorbar(x, y, xerr=xe, yerr=ye, marker="o", ms=4, lw=1.5, capsize=2, label=LABELS.get(m, m),
                        color=colors.get(m))
            if m == OURS or len(ds["methods"]) == 1:
                for (nn, _), xi, yi in zip(pts, x, y):
                    ax.annotate(f"N={nn}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_yscale("symlog", linthresh=1e-2)
        ax.set_ylim(bottom=0)  # a rate is never negative; without contacts the autoscale centres 0
        ax.set_xlabel("coverage time $T_{cov}$ (ticks)")
        ax.set_ylabel("contact rate (per robot per 100 ticks)")
        ax.set_title(f"{ds['dataset']} ({counted(len(ds['maps']), 'map')}, {counted(len(ds['seeds']), 'seed')})",
                     fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def paper_comparison(rows: list[dict], source: Path, paper: list) -> dict:
    """`table1.comparison` of the rows against the paper's Table I (`paper`, read from `source`), or why the
    runs cannot be compared with it (no dataset of the paper's, a cell no run defines)."""
    from space_ti.sweep.table1 import comparison

    try:
        out = comparison(rows, paper)
    except SpaceError as exc:
        return {"source": str(source), "error": str(exc)}
    return {"source": str(source), **out}


def left_out_text(left_out: dict) -> str:
    """The runs of the database a report does not count, in words; empty when it counts them all."""
    notes = []
    failed, older = left_out.get("failed", 0), left_out.get("older", 0)
    if failed:
        notes.append(f"{counted(failed, 'failed run')} left out; `space-ti sweep ... --retry-failed` reruns "
                     f"{'them' if failed > 1 else 'it'}")
    if older:
        notes.append(f"{counted(older, 'older run')} of the same map, method, N, seed and parameters left out, "
                     f"stored by other model code")
    return "; ".join(notes)


def write_report(rows: list[dict], out_dir: Path, scenes: dict | None = None,
                 paper: dict | None = None, left_out: dict | None = None) -> tuple[dict[str, Path], list[Claim]]:
    """Every output file, and the paper's claims checked on the same numbers (also in the JSON and Markdown).
    `scenes` (`Store.scenes()`) are the floorplans the contact heat maps are drawn over; without them there
    are none. `paper` (`paper_comparison`) puts Table I beside the paper's, cell by cell. `left_out` counts
    the database's runs that `rows` do not hold (failed, older), so the files say what the numbers omit."""
    from space_ti.sweep import anatomy_report

    doc = build(rows)
    doc["left_out"] = {"failed": 0, "older": 0, **(left_out or {})}
    doc["notes"] = _notes()
    if paper is not None:
        doc["paper"] = paper
    claims = check_claims(doc)
    doc["claims"] = [c.as_dict() for c in claims]
    doc["claims_miss"] = claims_miss(claims).as_dict()
    doc["anatomy"] = anatomy_report.build(rows, _method_order)
    paths = {name: out_dir / name for name in OUTPUTS}
    for path in anatomy_report.write_heat_maps(doc["anatomy"], rows, scenes or {}, LABELS, _method_order, out_dir):
        paths[path.name] = path
    anatomy_report.write_tables(doc["anatomy"], LABELS, _tex_escape, paths)
    for name, text in (("table1.md", markdown(doc)), ("table1.tex", latex(doc))):
        with atomic_path(paths[name]) as tmp:
            tmp.write_text(text, encoding="utf-8")
    with atomic_path(paths["table1.csv"]) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerows(csv_rows(doc))
    write_json(paths["results.json"], doc)
    figure(doc, paths["fig1.png"], paths["fig1.pdf"])
    return paths, claims

