"""Statistics against closed forms and hand-computed values; Table I and Fig. 1 from a fixed small table."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from space_ti.sweep.db import Store, result_row
from space_ti.sweep.report import build, write_report
from space_ti.sweep.stats import betainc, paired_t_test, summarize, t_cdf, t_ppf


# Closed forms of the t CDF for 1, 2 and 3 degrees of freedom, independent of the incomplete beta.
def cdf1(t):
    return 0.5 + math.atan(t) / math.pi


def cdf2(t):
    return 0.5 + t / (2.0 * math.sqrt(2.0 + t * t))


def cdf3(t):
    u = t / math.sqrt(3.0)
    return 0.5 + (u / (1.0 + u * u) + math.atan(u)) / math.pi


@given(st.floats(-50, 50))
@settings(max_examples=200, deadline=None)
def test_t_cdf_matches_closed_forms(t):
    for df, ref in ((1, cdf1), (2, cdf2), (3, cdf3)):
        assert t_cdf(t, df) == pytest.approx(ref(t), abs=1e-12)
        assert t_cdf(t, df) + t_cdf(-t, df) == pytest.approx(1.0, abs=1e-12)


def test_t_distribution_known_values():
    # Printed tables: two-sided 5 % critical values, and scipy.stats.t.sf(2, 5) = 0.050969739...
    assert t_ppf(0.975, 10) == pytest.approx(2.228138852, abs=1e-8)
    assert t_ppf(0.975, 1) == pytest.approx(12.70620474, abs=1e-7)
    assert t_ppf(0.975, 30) == pytest.approx(2.042272456, abs=1e-8)
    assert 1 - t_cdf(2.0, 5) == pytest.approx(0.0509697394, abs=1e-9)
    assert t_cdf(1.959963985, 1e7) == pytest.approx(0.975, abs=1e-6)  # large df: the normal
    assert betainc(2, 3, 0.4) == pytest.approx(0.5248, abs=1e-12)  # polynomial: 1 - sum_{j<2} C(4,j).4^j.6^(4-j)
    assert betainc(0.5, 0.5, 0.5) == pytest.approx(0.5, abs=1e-12)
    with pytest.raises(ValueError):
        betainc(1, 1, 1.5)


def test_summary_and_paired_test_by_hand():
    s = summarize([1.0, 2.0, 3.0, 4.0])
    sd = math.sqrt(5.0 / 3.0)  # squared deviations 2.25 + 0.25 + 0.25 + 2.25 over n - 1 = 3
    assert (s.n, s.mean, s.sd, s.se) == (4, 2.5, pytest.approx(sd), pytest.approx(sd / 2))
    assert s.ci == pytest.approx(3.182446305 * sd / 2, rel=1e-8)  # t_{0.975, 3}
    assert math.isnan(summarize([7.0]).ci) and summarize([]).n == 0
    # d = (0, 1, 2, 4): mean 1.75, sd sqrt(8.75 / 3), t = 1.75 / (sd / 2), df 3.
    t, p, n = paired_t_test([1, 2, 3, 5], [1, 1, 1, 1])
    t_hand = 1.75 / (math.sqrt(8.75 / 3.0) / 2.0)
    assert n == 4 and t == pytest.approx(t_hand) and p == pytest.approx(2 * (1 - cdf3(t_hand)), abs=1e-12)
    assert paired_t_test([1, 2], [1, 2])[1] == 1.0 and paired_t_test([2, 3], [1, 2])[1] == 0.0


# ---------------------------------------------------------------------------------------------- the report
def fixed_rows():
    """2 maps x 2 seeds at N = 64 of frontier, mmpf and space, plus one censored space run at N = 16."""
    rates = {"frontier": [0.5, 0.7, 0.4, 0.6], "mmpf": [0.2, 0.3, 0.2, 0.1], "space": [0.1, 0.1, 0.2, 0.0]}
    tcov = {"frontier": [800, 900, 1000, 900], "mmpf": [900, 900, 950, 1000], "space": [820, 880, 1100, 900]}
    out = []
    for method in rates:
        for i, (m, seed) in enumerate([("a", 1), ("a", 2), ("b", 1), ("b", 2)]):
            out.append(row(method, 64, m, seed, rates[method][i], tcov[method][i]))
    out.append(row("space", 16, "a", 1, 0.0, None, ticks=15000))
    return out


def row(method, n, map_name, seed, rate, t_cov, ticks=None):
    metrics = {"t_cov": t_cov, "censored": t_cov is None, "ticks": ticks or t_cov, "coverage": 0.95,
               "contact_rate": rate, "wall_contact_rate": 1.0, "contacts": int(round(rate * 1000)),
               "wall_contacts": 5, "path_length": 100.0, "path_per_area": 2.0 if method == "space" else 2.1,
               "coverage_curve": [0.0, 0.5, 0.95]}
    task = {"dataset": "Homes", "map_name": map_name, "map_spec": f"{map_name}.json", "map_hash": f"h{map_name}",
            "map_scale": 1.0, "scene_hash": f"s{map_name}", "method": method, "robots": n, "config": {"max_time": 1500.0}, "runs": [("k", seed)]}
    result = {"key": f"{method}-{n}-{map_name}-{seed}", "seed": seed, "status": "ok", "metrics": metrics,
              "robot_ticks": 1}
    return result_row(task, "test", result, {"space_ti": "t"})


def test_table_numbers_by_hand():
    doc = build(fixed_rows())
    (ds,) = doc["datasets"]
    assert ds["maps"] == ["a", "b"] and ds["seeds"] == [1, 2] and ds["methods"] == ["frontier", "mmpf", "space"]
    r16, r64 = ds["rows"]
    assert r16["N"] == 16 and r16["methods"]["space"]["censored"] == 1 and r16["space_vs_frontier"] is None
    fr, sp = r64["methods"]["frontier"], r64["methods"]["space"]
    assert fr["contact_rate"]["mean"] == pytest.approx(0.55) and sp["contact_rate"]["mean"] == pytest.approx(0.1)
    sd = math.sqrt(((0.05) ** 2 * 2 + (0.15) ** 2 * 2) / 3)
    assert fr["contact_rate"]["ci95"] == pytest.approx(3.182446305 * sd / 2, rel=1e-8)
    cmp_ = r64["space_vs_frontier"]
    assert cmp_["gain"] == pytest.approx(5.5) and cmp_["pairs"] == 4
    assert cmp_["delta_t_cov_pct"] == pytest.approx(100 * (925 - 900) / 900)
    assert cmp_["no_more_contacts"] == 1.0
    d = [0.4, 0.6, 0.2, 0.6]
    t_hand = (sum(d) / 4) / (summarize(d).sd / 2)
    assert cmp_["p"] == pytest.approx(2 * (1 - cdf3(t_hand)), abs=1e-12)


def test_report_files_parse(tmp_path):
    paths = write_report(fixed_rows(), tmp_path)
    md = paths["table1.md"].read_text()
    assert "**0.100 ± " in md and "5.5x" in md and "lower bound" in md
    assert "| 16 | -- | -- | **0.000" in md and "1/1" in md  # the censored N = 16 run is counted
    table = list(csv.DictReader(paths["table1.csv"].open()))
    assert [r["N"] for r in table] == ["16", "64"]
    assert float(table[1]["safety_gain"]) == pytest.approx(5.5)
    assert float(table[1]["frontier_contact_rate"]) == pytest.approx(0.55)
    doc = json.loads(paths["results.json"].read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert doc["datasets"][0]["rows"][1]["space_vs_frontier"]["gain"] == pytest.approx(5.5)
    assert paths["fig1.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert paths["fig1.pdf"].read_bytes()[:5] == b"%PDF-"
    tex = paths["table1.tex"].read_text()
    assert r"\textbf{0.100 $\pm$" in tex and tex.count(r"\\") >= 3



def test_report_of_one_contact_free_map_counts_in_the_singular_and_keeps_rates_non_negative(tmp_path):
    from space_ti.sweep.report import fig1

    rows = [row(m, 16, "a", 1, 0.0, 700) for m in ("frontier", "space")]
    paths = write_report(rows, tmp_path)
    assert "## Homes: 1 map, 1 seed" in paths["table1.md"].read_text()
    assert "1 map, 1 seed" in paths["table1.tex"].read_text()
    fig = fig1(build(rows))
    (ax,) = fig.axes
    assert ax.get_ylim()[0] >= 0, "no negative contact-rate axis"
    assert ax.get_title() == "Homes (1 map, 1 seed)"

def test_report_cli(tmp_path):
    db = tmp_path / "r.sqlite"
    with Store(db) as store:
        for r in fixed_rows():
            store.put(r)
        failed = dict(fixed_rows()[0], key="bad", status="failed", error="boom")
        store.put(failed)
        store.put(dict(fixed_rows()[0], key="bad", status="ok"))  # a retry that succeeded replaces it
        store.put(dict(fixed_rows()[0], contact_rate=99.0))  # a finished run is never overwritten
    con = sqlite3.connect(db)
    assert con.execute("SELECT status FROM runs WHERE key = 'bad'").fetchone()[0] == "ok"
    assert con.execute("SELECT MAX(contact_rate) FROM runs").fetchone()[0] < 99
    con.close()
    out = tmp_path / "rep"
    res = subprocess.run([sys.executable, "-m", "space_ti.cli", "report", str(db), "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert (out / "fig1.png").is_file() and str(out / "table1.md") in res.stdout
    missing = subprocess.run([sys.executable, "-m", "space_ti.cli", "report", str(tmp_path / "none.sqlite")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and missing.stderr.strip() == \
        f"space-ti: error: {tmp_path / 'none.sqlite'}: no such results database"
