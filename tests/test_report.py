"""Statistics against closed forms and hand-computed values; Table I and Fig. 1 from a fixed small table."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from space_ti.sweep.db import Store, result_row
from space_ti.errors import SpaceError
from space_ti.sweep.claims import check_claims
from space_ti.sweep.report import as_readings, build, flagged, markdown, write_report
from space_ti.sweep.stats import WILCOXON_ZERO_METHOD, paired_t_test, summarize, t_quantile, wilcoxon_signed_rank


def test_t_quantile_known_values():
    # Printed tables of two-sided 5 % critical values.
    assert t_quantile(0.975, 10) == pytest.approx(2.228138852, abs=1e-8)
    assert t_quantile(0.975, 1) == pytest.approx(12.70620474, abs=1e-7)
    assert t_quantile(0.975, 30) == pytest.approx(2.042272456, abs=1e-8)
    for bad in ((0.0, 3), (1.0, 3), (0.5, 0)):
        with pytest.raises(ValueError):
            t_quantile(*bad)


def test_summary_and_paired_t_by_hand():
    s = summarize([1.0, 2.0, 3.0, 4.0])
    sd = math.sqrt(5.0 / 3.0)  # squared deviations 2.25 + 0.25 + 0.25 + 2.25 over n - 1 = 3
    assert (s.n, s.mean, s.sd, s.se) == (4, 2.5, pytest.approx(sd), pytest.approx(sd / 2))
    assert s.ci == pytest.approx(3.182446305 * sd / 2, rel=1e-8)  # t_{0.975, 3}
    assert math.isnan(summarize([7.0]).ci) and summarize([]).n == 0
    assert summarize([1.0, math.nan, 3.0, math.inf]).n == 2
    # d = (0, 1, 2, 4): mean 1.75, sd sqrt(8.75 / 3), t = 1.75 / (sd / 2), df 3; the df-3 t CDF in closed form.
    res = paired_t_test([1, 2, 3, 5], [1, 1, 1, 1])
    t_hand = 1.75 / (math.sqrt(8.75 / 3.0) / 2.0)
    u = t_hand / math.sqrt(3.0)
    p_hand = 2 * (0.5 - (u / (1.0 + u * u) + math.atan(u)) / math.pi)
    assert res.n == 4 and res.statistic == pytest.approx(t_hand) and res.p == pytest.approx(p_hand, abs=1e-12)


def test_paired_t_edge_cases():
    assert paired_t_test([0, 0, 0], [0, 0, 0]) == (0.0, 1.0, 3)            # all differences zero
    assert paired_t_test([2, 3], [1, 2]) == (math.inf, 0.0, 2)            # constant nonzero difference
    one = paired_t_test([1.0], [0.0])
    assert one.n == 1 and math.isnan(one.p) and math.isnan(paired_t_test([], []).p)
    # A NaN or infinity on either side drops that pair, not the whole sample.
    with_nan = paired_t_test([1, 2, 3, 5, math.nan, 9], [1, 1, 1, 1, 4, math.inf])
    assert with_nan == paired_t_test([1, 2, 3, 5], [1, 1, 1, 1])
    with pytest.raises(ValueError):
        paired_t_test([1, 2], [1])


def test_wilcoxon_known_values():
    # Exact null distribution, n = 6 distinct nonzero |d|: 2 of the 2^6 sign patterns give W = 0 (two-sided).
    res = wilcoxon_signed_rank([2, 3, 4, 5, 6, 7], [1, 1, 1, 1, 1, 1])
    assert (res.statistic, res.n) == (0.0, 6) and res.p == pytest.approx(2 / 64)
    # d = (1, -2, 3, 4, 5): W- = 2; the rank sets summing to at most 2 are {}, {1}, {2}: P = 3 / 32, doubled.
    res = wilcoxon_signed_rank([2, -1, 4, 5, 6], [1, 1, 1, 1, 1])
    assert res.statistic == 2.0 and res.p == pytest.approx(6 / 32)
    # Ties: ranks averaged; exhaustive sign permutations up to 13 pairs, as scipy documents.
    d = [0.5, 0.5, 1.0, 1.0, -0.5, 2.0, 2.0, 3.0]
    ref = stats.wilcoxon(d, zero_method="wilcox")
    res = wilcoxon_signed_rank(d, [0.0] * len(d))
    assert (res.statistic, res.p, res.n) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue), 8)


def test_wilcoxon_edge_cases():
    assert WILCOXON_ZERO_METHOD == "wilcox"
    assert wilcoxon_signed_rank([0, 0, 0], [0, 0, 0]) == (0.0, 1.0, 0)     # every pair tied: no evidence
    assert wilcoxon_signed_rank([], []) == (0.0, 1.0, 0)
    assert wilcoxon_signed_rank([3.0], [1.0]) == (0.0, 1.0, 1)            # one pair cannot reject
    # Zero differences are dropped before ranking (scipy's zero_method="wilcox"): the same as without them.
    assert wilcoxon_signed_rank([0, 0, 2, 3, 4, 5, 6, 7, 0], [0, 0, 1, 1, 1, 1, 1, 1, 0]) == \
        wilcoxon_signed_rank([2, 3, 4, 5, 6, 7], [1] * 6)
    assert wilcoxon_signed_rank([2, 3, math.nan, 4, 5, 6, 7], [1, 1, 1, 1, 1, 1, 1]).n == 6


@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=2, max_size=40))
@settings(max_examples=100, deadline=None)
def test_tests_agree_with_scipy(pairs):
    a = np.array([p[0] for p in pairs], float) / 4
    b = np.array([p[1] for p in pairs], float) / 4
    d = a - b
    if np.any(d != 0):
        ref = stats.wilcoxon(d[d != 0])
        got = wilcoxon_signed_rank(a, b)
        assert got.statistic == ref.statistic and got.p == pytest.approx(ref.pvalue, rel=1e-12)
    if np.ptp(d) > 0:
        ref = stats.ttest_rel(a, b)
        got = paired_t_test(a, b)
        assert got.statistic == pytest.approx(ref.statistic, rel=1e-9) and got.p == pytest.approx(ref.pvalue, rel=1e-9)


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


def test_distance_a_robot_moves_in_a_tick_is_path_over_robots_and_t_cov():
    """Path per covered area is N x T_cov x distance per robot-tick / area; the report keeps the third factor,
    to T_cov (the ticks run for a censored run), so a spread of paths can be told from a spread of times."""
    doc = build(fixed_rows())
    n16, n64 = doc["datasets"][0]["rows"]
    assert n64["methods"]["frontier"]["distance_per_tick"]["mean"] == pytest.approx(
        np.mean([100.0 / (64 * t) for t in (800, 900, 1000, 900)]), rel=1e-12)
    assert n16["methods"]["space"]["distance_per_tick"]["mean"] == pytest.approx(100.0 / (16 * 15000), rel=1e-12)
    text = markdown(doc)
    assert "Distance a robot moves in a tick to T_cov (mm), Homes" in text
    assert f"| 64 | {1000 * np.mean([100.0 / (64 * t) for t in (800, 900, 1000, 900)]):.2f} |" in text


def test_delta_has_the_interval_of_its_paired_differences():
    """Δ = (SPACE's mean T_cov - frontier's) / frontier's over the pairs, ± the paired differences' 95 %
    t-interval over the same denominator: four pairs tell a 2.8 % difference apart from none only loosely."""
    doc = build(fixed_rows())
    cmp_ = doc["datasets"][0]["rows"][1]["space_vs_frontier"]
    diffs = np.array([820 - 800, 880 - 900, 1100 - 1000, 900 - 900], dtype=float)
    half = stats.t.ppf(0.975, 3) * diffs.std(ddof=1) / 2
    assert cmp_["delta_t_cov_pct"] == pytest.approx(100 * 25 / 900, rel=1e-12)
    assert cmp_["delta_t_cov_ci95_pct"] == pytest.approx(100 * half / 900, rel=1e-9)
    assert f"| +2.8 ± {100 * half / 900:.1f}% |" in markdown(doc)
    four = next(c for c in check_claims(doc) if c.id == "4")
    check = next(chk for chk in four.checks if chk["N"] == 64)
    assert check["delta_ci95"] == pytest.approx(100 * half / 900, rel=1e-9), "claim 4's check shows the interval"


def test_a_reading_is_reported_as_its_method_and_is_no_other_configuration():
    def reading(method, base_key, base, rate):
        r = row(method, 64, "a", 1, rate, 900)
        return {**r, "config": json.dumps({"max_time": 1500.0, base_key: base})}

    rows = fixed_rows() + [reading("lane", "lane_base", "frontier", 0.5), reading("lane+space", "lane_base", "space", 0.2),
                           reading("alloc+density", "alloc_base", "density", 0.3)]
    (ds,) = build(rows)["datasets"]
    assert ds["methods"] == ["frontier", "mmpf", "lane", "space", "alloc+density", "lane+space"]
    assert ds["configurations"] == 1, "a reading is a method, not another parameter set"
    (ds,) = build(as_readings(rows, ["lane+space"]))["datasets"]
    assert ds["methods"] == ["frontier", "mmpf", "lane", "space", "alloc+density"]
    assert ds["rows"][1]["methods"]["lane"]["contact_rate"]["mean"] == pytest.approx(0.2)
    with pytest.raises(SpaceError, match="one reading per method"):
        as_readings(rows, ["lane+space", "lane+density"])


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
    assert cmp_["p"] == pytest.approx(stats.ttest_rel([0.5, 0.7, 0.4, 0.6], [0.1, 0.1, 0.2, 0.0]).pvalue)
    # d = (0.4, 0.6, 0.2, 0.6): all positive, ranks 2, 3.5, 1, 3.5; W = 0 and with the tie every one of the 16
    # sign patterns is enumerated: W <= 0 only when all signs agree, 2 of 16.
    assert (cmp_["wilcoxon_w"], cmp_["wilcoxon_pairs"]) == (0.0, 4) and cmp_["wilcoxon_p"] == pytest.approx(2 / 16)


def test_flagged_runs_counted_and_left_out_of_the_comparison():
    """Runs covered at placement (T_cov = 0) or inside the 50-tick start-up window are flagged per cell, and
    their (map, seed) pairs never count as a win or towards the gain."""
    rows = fixed_rows()
    rows += [row("frontier", 64, "c", 1, 0.0, 0), row("space", 64, "c", 1, 0.0, 0),
             row("frontier", 64, "c", 2, 5.0, 50), row("space", 64, "c", 2, 9.0, 40),
             row("space", 64, "c", 3, 9.0, 51)]                    # one tick past the window: not flagged
    r64 = build(rows)["datasets"][0]["rows"][1]
    assert r64["methods"]["frontier"]["flagged"] == 2 and r64["methods"]["space"]["flagged"] == 2
    assert r64["methods"]["mmpf"]["flagged"] == 0
    cmp_ = r64["space_vs_frontier"]
    assert (cmp_["pairs"], cmp_["flagged_pairs"]) == (4, 2)
    assert cmp_["gain"] == pytest.approx(5.5) and cmp_["no_more_contacts"] == 1.0
    assert cmp_["delta_t_cov_pct"] == pytest.approx(100 * (925 - 900) / 900)
    md = markdown(build(rows))
    assert "| 0/17 | 4/17 |" in md    # censored, flagged at N = 64
    # The window is the stored run's own: 10 s at 0.1 s ticks is 100 ticks.
    longer = dict(row("space", 64, "c", 3, 9.0, 80), config=json.dumps({"startup_window": 10.0, "future_key": 1}))
    assert flagged(longer) and not flagged(row("space", 64, "c", 3, 9.0, 80))
    assert not flagged(row("space", 16, "a", 1, 0.0, None, ticks=15000))


def test_no_more_contacts_counts_only_pairs_with_a_contact():
    rows = [row(m, 64, "a", seed, 0.0, 800) for m in ("frontier", "space") for seed in (1, 2, 3)]
    rows += [row("frontier", 64, "a", 4, 0.2, 800), row("space", 64, "a", 4, 0.3, 800)]
    cmp_ = build(rows)["datasets"][0]["rows"][0]["space_vs_frontier"]
    assert (cmp_["pairs"], cmp_["pairs_with_contact"], cmp_["no_more_contacts"]) == (4, 1, 0.0)
    assert build(rows[:6])["datasets"][0]["rows"][0]["space_vs_frontier"]["no_more_contacts"] is None


def test_report_files_parse(tmp_path):
    paths, _ = write_report(fixed_rows(), tmp_path)
    md = paths["table1.md"].read_text()
    assert "**0.100 ± " in md and "5.5x" in md and "lower bound" in md
    # The signed-rank p (2/16) beside the t-test's in every format.
    assert "| p | W p | ≤ |" in md and "| 5.5x | 0.018 | 0.125 | 100% |" in md and "zero_method='wilcox'" in md
    assert "| 16 | -- | -- | **0.000" in md and "1/1" in md  # the censored N = 16 run is counted
    table = list(csv.DictReader(paths["table1.csv"].open()))
    assert [r["N"] for r in table] == ["16", "64"]
    assert float(table[1]["safety_gain"]) == pytest.approx(5.5)
    assert float(table[1]["frontier_contact_rate"]) == pytest.approx(0.55)
    assert float(table[1]["wilcoxon_p_value"]) == pytest.approx(0.125) and table[1]["wilcoxon_pairs"] == "4"
    doc = json.loads(paths["results.json"].read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert doc["datasets"][0]["rows"][1]["space_vs_frontier"]["gain"] == pytest.approx(5.5)
    assert doc["datasets"][0]["rows"][1]["space_vs_frontier"]["wilcoxon_p"] == pytest.approx(0.125)
    assert paths["fig1.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert paths["fig1.pdf"].read_bytes()[:5] == b"%PDF-"
    tex = paths["table1.tex"].read_text()
    assert r"\textbf{0.100 $\pm$" in tex and tex.count(r"\\") >= 3
    assert r"$p$ & $p_W$ & $\le$" in tex and "& 0.018 & 0.125 & 100\\% \\\\" in tex



def test_report_of_one_contact_free_map_counts_in_the_singular_and_keeps_rates_non_negative(tmp_path):
    from space_ti.sweep.report import fig1

    rows = [row(m, 16, "a", 1, 0.0, 700) for m in ("frontier", "space")]
    paths, _ = write_report(rows, tmp_path)
    assert "## Homes: 1 map, 1 seed" in paths["table1.md"].read_text()
    assert "1 map, 1 seed" in paths["table1.tex"].read_text()
    fig = fig1(build(rows))
    (ax,) = fig.axes
    assert ax.get_ylim()[0] >= 0, "no negative contact-rate axis"
    assert ax.get_title() == "Homes (1 map, 1 seed)"


def test_a_run_stored_again_by_other_model_code_counts_once(tmp_path):
    """A folder swept again after a model change holds each (map, method, N, seed, parameters) under two keys:
    the report counts the newest run alone, and says how many it left out: on the console, in table1.md and
    in results.json, so a table read later says what it omits."""
    db = tmp_path / "r.sqlite"
    with Store(db) as store:
        for r in fixed_rows():
            store.put(r)
        store.put(dict(fixed_rows()[0], key="old-model", contact_rate=5.0))
        store.put(dict(fixed_rows()[1], key="other-seed", seed=9, contact_rate=0.6))
        store.put(dict(fixed_rows()[2], key="broken", seed=7, status="failed", error="boom"))
    con = sqlite3.connect(db)
    with con:
        con.execute("UPDATE runs SET finished_at = '2000-01-01T00:00:00.000Z' WHERE key = 'old-model'")
    con.close()
    from space_ti.sweep.report import latest_runs

    with Store(db, create=False) as store:
        rows, older = latest_runs(store.rows())
    assert older == 1 and len(rows) == len(fixed_rows()) + 1 and "old-model" not in {r["key"] for r in rows}
    r64 = build(rows)["datasets"][0]["rows"][1]
    assert r64["methods"]["frontier"]["runs"] == 5
    assert r64["methods"]["frontier"]["contact_rate"]["mean"] == pytest.approx((0.5 + 0.7 + 0.4 + 0.6 + 0.6) / 5)
    res = subprocess.run([sys.executable, "-m", "space_ti.cli", "report", str(db), "-o", str(tmp_path / "rep")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    said = ("1 failed run left out; `space-ti sweep ... --retry-failed` reruns it; 1 older run of the same map, "
            "method, N, seed and parameters left out, stored by other model code")
    assert res.stdout.startswith(f"report of {len(rows)} runs ({said}):\n"), res.stdout
    assert f"Not counted: {said}." in (tmp_path / "rep" / "table1.md").read_text()
    assert json.loads((tmp_path / "rep" / "results.json").read_text())["left_out"] == {"failed": 1, "older": 1}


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
    # The claims end the output, and are in the Markdown and the JSON.
    assert res.stdout.rstrip().splitlines()[-3:] == [
        "(7) undecided: Path length per covered area is within 5 % across the five methods ((max - min) / min) at "
        "every N.", "    Homes N=16: undecided; path_per_area {frontier --, mmpf --, alloc --, lane --, space 2}",
        "    Homes N=64: undecided; path_per_area {frontier 2.1, mmpf 2.1, alloc --, lane --, space 2}"]
    assert "(2) FAILS: SPACE's safety gain" in res.stdout and "    Homes N=64: FAILS; gain 5.5, p 0.0182" in res.stdout
    assert "## The paper's claims" in (out / "table1.md").read_text()
    # The retry replaced the failure; it is the first row's run under another key, so one of the two is left out.
    assert json.loads((out / "results.json").read_text())["left_out"] == {"failed": 0, "older": 1}
    claims = json.loads((out / "results.json").read_text())["claims"]
    assert [c["holds"] for c in claims] == [None, False, True, False, True, None, None]
    # How far the claims are from holding: gain 5.5x and p 0.018 (in range, p out), Δ +2.8 %, undecided claims.
    from space_ti.sweep.claims import MISS_CAP

    miss = json.loads((out / "results.json").read_text())["claims_miss"]
    delta = next(chk["delta_t_cov_pct"] for chk in claims[3]["checks"] if chk["N"] == 64)
    assert 2.7 < delta < 2.9
    assert miss["misses"] == pytest.approx({"1": MISS_CAP, "2": 0.0, "3": 0.0, "4": math.log(delta / 2.0), "5": 0.0,
                                            "6": MISS_CAP, "7": MISS_CAP}, rel=1e-12)
    assert f"the paper's claims on these runs, claims miss {miss['value']:.3f} (RMS {miss['rms']:.3f}; " in res.stdout
    assert f"Claims miss {miss['value']:.3f} (RMS {miss['rms']:.3f})" in (out / "table1.md").read_text()
    missing = subprocess.run([sys.executable, "-m", "space_ti.cli", "report", str(tmp_path / "none.sqlite")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and missing.stderr.strip() == \
        f"space-ti: error: {tmp_path / 'none.sqlite'}: no such results database"
