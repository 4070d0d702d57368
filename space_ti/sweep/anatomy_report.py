"""The contact anatomy of a results database: shares of the counted contact pair-ticks by place, encounter
and phase per (dataset, N, method), as Markdown, LaTeX and CSV, and a heat map of where the contacts were,
one panel per method, over the floorplan of one map per dataset.

Shares are pooled: the split counts of every run of a cell summed, over the cell's summed contacts, so a
run weighs by its contacts and the shares of one kind add up to 100 %. Runs stored before the anatomy was
counted (NULL counts) are left out and counted apart.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from space_ti.anatomy import KINDS
from space_ti.io import atomic_path

HEADINGS = {"start": "start", "narrow": "narrow", "corridor": "corridor", "room": "room", "head_on": "head-on",
            "crossing": "crossing", "following": "following", "jam": "jam", "first": "first 10%",
            "middle": "middle", "last": "last 10%"}
SPLIT = [(kind, name) for kind, names in KINDS.items() for name in names]


def has_anatomy(row: dict) -> bool:
    return row.get("where_start") is not None


def build(rows: list[dict], method_order) -> dict:
    """Per dataset and N, per method: runs, counted contact pair-ticks, the split counts and shares."""
    out = []
    for ds in dict.fromkeys(r["dataset"] for r in rows):
        ds_rows = [r for r in rows if r["dataset"] == ds]
        entry = {"dataset": ds, "without_anatomy": sum(not has_anatomy(r) for r in ds_rows), "rows": []}
        for n in sorted({r["robots"] for r in ds_rows}):
            methods = {}
            for m in method_order({r["method"] for r in ds_rows}):
                runs = [r for r in ds_rows if r["robots"] == n and r["method"] == m and has_anatomy(r)]
                if not runs:
                    continue
                contacts = sum(r["contacts"] for r in runs)
                counts = {f"{k}_{name}": sum(r[f"{k}_{name}"] for r in runs) for k, name in SPLIT}
                shares = {c: (v / contacts if contacts else None) for c, v in counts.items()}
                methods[m] = {"runs": len(runs), "contacts": contacts, "counts": counts, "shares": shares}
            if methods:
                entry["rows"].append({"N": n, "methods": methods})
        out.append(entry)
    return {"datasets": out}


def _pct(x) -> str:
    return "--" if x is None else f"{100 * x:.1f}"


def notes() -> list[str]:
    return ["Shares (%) of the counted contact pair-ticks (after the start-up window, to T_cov) of every run of "
            "the cell, pooled; each of the three groups of columns (where: start ... room; encounter: head-on "
            "... jam; when: first 10% ... last 10%) adds up to 100. Where: the cell of the pair's midpoint (start area, doorway or narrow passage, "
            "corridor, room; thresholds in `space-ti params`, narrow_width ... start_radius). Encounter: jam if "
            "both robots move slower than 0.25 wheel_speed, else by the angle between the headings: head-on "
            "beyond 135 degrees, following within 45, crossing between. When: the first and last tenth of the "
            "counted stretch, and the middle."]


def markdown(doc: dict, labels: dict) -> str:
    lines = ["# Contact anatomy: where, in which encounter and when the contacts happen", ""]
    head = ["N", "method", "runs", "pair-ticks"] + [HEADINGS[name] for _, name in SPLIT]
    for ds in doc["datasets"]:
        lines += [f"## {ds['dataset']}", ""]
        if ds["without_anatomy"]:
            lines += [f"{ds['without_anatomy']} runs were stored without an anatomy and are left out.", ""]
        lines += ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
        for row in ds["rows"]:
            for m, c in row["methods"].items():
                cells = [str(row["N"]), labels.get(m, m), str(c["runs"]), f"{c['contacts']:,}"]
                cells += [_pct(c["shares"][f"{k}_{name}"]) for k, name in SPLIT]
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        if "heat_map" in ds:
            lines += [f"![contact heat map]({ds['heat_map']['file']})", "", f"*{ds['heat_map']['caption']}*", ""]
    lines += ["Notes:", ""] + [f"- {n}" for n in notes()] + [""]
    return "\n".join(lines)


def latex(doc: dict, labels: dict, escape) -> str:
    lines = [r"\begin{tabular}{@{}rlrr" + "r" * len(SPLIT) + "@{}}", r"\toprule",
             r"& & & & \multicolumn{4}{c}{where} & \multicolumn{4}{c}{encounter} & \multicolumn{3}{c}{when} \\",
             "$N$ & method & runs & pair-ticks & " + " & ".join(escape(HEADINGS[name]) for _, name in SPLIT) + r" \\",
             r"\midrule"]
    for i, ds in enumerate(doc["datasets"]):
        if i:
            lines.append(r"\midrule")
        lines.append(rf"\multicolumn{{{4 + len(SPLIT)}}}{{@{{}}l}}{{\textit{{{escape(ds['dataset'])}}}}}\\")
        for row in ds["rows"]:
            for m, c in row["methods"].items():
                cells = [str(row["N"]), escape(labels.get(m, m)), str(c["runs"]), str(c["contacts"])]
                cells += [_pct(c["shares"][f"{k}_{name}"]) for k, name in SPLIT]
                lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", ""] + ["% " + escape(n) for n in notes()]
    return "\n".join(lines) + "\n"


def csv_rows(doc: dict) -> list[list]:
    names = [f"{k}_{name}" for k, name in SPLIT]
    out = [["dataset", "N", "method", "runs", "contacts"] + names + [f"{c}_share" for c in names]]
    for ds in doc["datasets"]:
        for row in ds["rows"]:
            for m, c in row["methods"].items():
                shares = ["" if c["shares"][x] is None else c["shares"][x] for x in names]
                out.append([ds["dataset"], row["N"], m, c["runs"], c["contacts"]] + [c["counts"][x] for x in names]
                           + shares)
    return out


def write_tables(doc: dict, labels: dict, escape, paths: dict[str, Path]) -> None:
    for name, text in (("anatomy.md", markdown(doc, labels)), ("anatomy.tex", latex(doc, labels, escape))):
        with atomic_path(paths[name]) as tmp:
            tmp.write_text(text, encoding="utf-8")
    with atomic_path(paths["anatomy.csv"]) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerows(csv_rows(doc))


# ---------------------------------------------------------------------------------------------- heat maps
def heat_choice(ds_rows: list[dict], scenes: dict) -> tuple[str, int, str] | None:
    """(map, N, scene hash) a dataset's heat map shows: its largest N, and there the map with the most
    counted contacts over all methods and seeds (ties by name); None without a stored heat map and scene."""
    usable = [r for r in ds_rows if r.get("contact_heat") is not None and r["scene_hash"] in scenes]
    if not usable:
        return None
    n = max(r["robots"] for r in usable)
    totals: dict[tuple[str, str], int] = {}
    for r in usable:
        if r["robots"] == n:
            totals[(r["map"], r["scene_hash"])] = totals.get((r["map"], r["scene_hash"]), 0) + r["contacts"]
    (name, scene), _ = min(totals.items(), key=lambda kv: (-kv[1], kv[0][0]))
    return name, n, scene


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower() or "dataset"


def heat_panels(occ: np.ndarray, heats: list[np.ndarray], px_per_cell: float) -> list[np.ndarray]:
    """The floorplan with each heat map over it: cells with contacts coloured on one log scale for all panels,
    so they compare."""
    import matplotlib

    from space_ti.render.frame import map_cells, scale_cells

    top = max((int(h.max()) for h in heats), default=0)
    cmap = matplotlib.colormaps["YlOrRd"]
    base = map_cells(occ, None)
    panels = []
    for heat in heats:
        img = base.copy()
        hot = heat[::-1] > 0
        level = np.log1p(heat[::-1][hot]) / np.log1p(max(top, 1))
        img[hot] = (np.asarray(cmap(0.25 + 0.75 * level))[:, :3] * 255).astype(np.uint8)
        panels.append(scale_cells(img, px_per_cell))
    return panels


def heat_figure(ds_rows: list[dict], scenes: dict, labels: dict, method_order, path: Path) -> str | None:
    """Draw the dataset's heat map figure at `path` (PNG); returns its caption, or None if it has none."""
    from space_ti.render.trajectories import save_grid
    from space_ti.sweep.db import decode_grid

    choice = heat_choice(ds_rows, scenes)
    if choice is None:
        return None
    name, n, scene_hash = choice
    scene = scenes[scene_hash]
    chosen = [r for r in ds_rows if r["scene_hash"] == scene_hash and r["robots"] == n
              and r.get("contact_heat") is not None]
    methods = method_order({r["method"] for r in chosen})
    heats, seeds = [], {}
    for m in methods:
        runs = [r for r in chosen if r["method"] == m]
        heats.append(sum(decode_grid(r["contact_heat"]) for r in runs))
        seeds[m] = sorted(r["seed"] for r in runs)
    occ = scene["occ"]
    px_per_cell = max(0.5, min(4.0, 480.0 / occ.shape[1]))
    titles = [f"{labels.get(m, m)} ({int(h.sum()):,})" for m, h in zip(methods, heats)]
    save_grid([heat_panels(occ, heats, px_per_cell)], [f"N = {n}"], titles, path,
              px_per_m=px_per_cell / scene["cell"], width_in=max(7.0, 1.6 * len(methods)))
    seed_sets = {tuple(s) for s in seeds.values()}
    seed_text = (f"seeds {', '.join(map(str, seed_sets.pop()))}" if len(seed_sets) == 1
                 else "seeds " + "; ".join(f"{labels.get(m, m)} {', '.join(map(str, s))}" for m, s in seeds.items()))
    top = max(int(h.max()) for h in heats)
    return (f"Contact heat map, {name} at N = {n} (the dataset's largest N, and there the map with the most "
            f"contacts), {seed_text} summed: counted contact pair-ticks per {scene['cell']:g} m cell of the "
            f"pair's midpoint, on one log colour scale for all panels (darkest {top:,}); each panel's total "
            f"in brackets.")


def write_heat_maps(doc: dict, rows: list[dict], scenes: dict, labels: dict, method_order, out_dir: Path) -> list[Path]:
    """Draw every dataset's heat map figure and note its file and caption in the dataset's entry of `doc`
    (from `build`); returns the files."""
    paths = []
    for ds in doc["datasets"]:
        path = out_dir / f"heat_{slug(ds['dataset'])}.png"
        caption = heat_figure([r for r in rows if r["dataset"] == ds["dataset"]], scenes, labels, method_order, path)
        if caption is not None:
            ds["heat_map"] = {"file": path.name, "caption": caption}
            paths.append(path)
    return paths
