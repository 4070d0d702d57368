"""Sensitivity screening and calibration: the loss on a hand-built database, the Morris analysis on a known
function, the claims map, a killed calibration resumed, the calibrated file used by run, sweep and
reproduce, and bad bounds as one-line errors."""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from space_ti.errors import SpaceError
from space_ti.sweep.db import Store

# Two procedural buildings (the training and the test half), two methods of Table I, a few seconds a run.
TINY = """
dataset = "HouseExpo"
maps = ["procedural:1", "procedural:2"]
methods = ["frontier", "space"]
robots = [16]
seeds = 1
batch_seeds = 1
[sim]
coverage_target = 0.3
max_time = 12.0
"""
PAPER = """dataset,robots,frontier,mmpf,alloc,lane,space,space_t_cov_ticks,space_delta_t_cov_percent
HouseExpo,16,0.000,0.000,0.000,0.000,0.000,1565,-38
HouseExpo,64,0.046,0.013,0.008,0.004,0.003,870,2
KTH,64,0.181,0.046,0.040,0.021,0.026,3972,2
"""


def cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "space_ti.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=900, **kw)


def one_line_error(res: subprocess.CompletedProcess, match: str) -> None:
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("space-ti: error: "), res.stderr
    assert match in lines[0], lines[0]


def _row(i: int, dataset: str, robots: int, method: str, rate, t_cov: int, censored: bool = False) -> dict:
    return {"key": f"k{i}", "status": "ok", "sweep": "hand", "dataset": dataset, "map": f"m{i % 2}",
            "map_spec": f"m{i % 2}", "map_hash": f"h{i % 2}", "method": method, "robots": robots, "seed": 1 + i % 2,
            "config": "{}", "t_cov": None if censored else t_cov, "censored": int(censored),
            "ticks": t_cov, "coverage": 0.95, "contact_rate": rate, "contacts": 0}


def test_the_loss_of_a_hand_built_database(tmp_path):
    from space_ti.sweep.table1 import RATE_FLOOR, loss, read_paper

    (tmp_path / "table1.csv").write_text(PAPER)
    spec = [  # (dataset, N, method, contact rates of two runs, coverage times)
        ("HouseExpo", 64, "frontier", (0.1, 0.3), (700, 900)),
        ("HouseExpo", 64, "mmpf", (0.0, 0.0), (800, 800)),       # zero: floored, as the paper's zeros are
        ("HouseExpo", 64, "alloc", (0.008, None), (800, 800)),   # a run without a defined rate is left out
        ("HouseExpo", 64, "lane", (0.004, 0.004), (800, 800)),
        ("HouseExpo", 64, "space", (0.004, 0.008), (850, 950)),
        ("HouseExpo", 64, "random", (9.0, 9.0), (800, 800)),     # not a method of Table I
        ("HouseExpo", 16, "frontier", (0.0001, 0.0), (1500, 1600)),
        ("HouseExpo", 16, "space", (0.0, 0.0002), (1000, 1000)),
        ("HouseExpo", 48, "space", (5.0, 5.0), (10, 10)),         # no such row in the paper
    ]
    db = tmp_path / "hand.sqlite"
    with Store(db) as store:
        i = 0
        for ds, n, m, rates, times in spec:
            for rate, t in zip(rates, times):
                store.put(_row(i, ds, n, m, rate, t, censored=(m == "space" and t == 950)))
                i += 1
        rows = store.rows()
    result = loss(rows, read_paper(tmp_path / "table1.csv"))
    ln = math.log
    expected = [
        ln(0.2 / 0.046), ln(RATE_FLOOR / 0.013), 0.0, 0.0, ln(0.006 / 0.003),  # the five rates at N = 64
        ln(900 / 870), ln((900 / 800) / 1.02),                                  # SPACE's T_cov, Δ as a ratio
        0.0, 0.0, ln(1000 / 1565), ln((1000 / 1550) / 0.62),                   # N = 16: rates under the floor
    ]
    assert len(result.terms) == len(expected) == 11, [(t[0].what, t[0].robots) for t in result.terms]
    assert result.value == pytest.approx(sum(e * e for e in expected) / len(expected), rel=1e-12)
    assert result.rms == pytest.approx(math.sqrt(result.value))
    from space_ti.sweep.table1 import bias_bound, rate_bias

    congested = expected[:5]  # the rate cells at N >= 64; N = 16's rates do not count
    assert rate_bias(result.terms) == {"HouseExpo": (pytest.approx(sum(congested) / 5, rel=1e-12), 5)}
    bound = bias_bound(result.terms)
    assert bound == pytest.approx(math.sqrt(5 * (sum(congested) / 5) ** 2 / 11), rel=1e-12)
    assert bound <= result.rms, "a lower bound of the RMS log-ratio"

    undefined = [r for r in rows if not (r["method"] == "lane" and r["robots"] == 64)]
    undefined += [_row(99, "HouseExpo", 64, "lane", None, 300)]
    with pytest.raises(SpaceError, match="HouseExpo N=64 lane: undefined"):
        loss(undefined, read_paper(tmp_path / "table1.csv"))


def test_the_report_sets_table_one_beside_the_papers_with_the_calibrations_loss(tmp_path):
    from space_ti.commands.report import report
    from space_ti.sweep.table1 import loss, read_paper

    (tmp_path / "table1.csv").write_text(PAPER)
    db = tmp_path / "hand.sqlite"
    with Store(db) as store:
        for i, (m, rate, t) in enumerate((("frontier", 0.46, 800), ("space", 0.003, 880), ("mmpf", 0.0, 800))):
            store.put(_row(i, "HouseExpo", 64, m, rate, t))
        rows = store.rows()
    expected = loss(rows, read_paper(tmp_path / "table1.csv"))
    report(str(db), str(tmp_path / "rep"), paper=(tmp_path / "table1.csv", read_paper(tmp_path / "table1.csv")))
    doc = json.loads((tmp_path / "rep" / "results.json").read_text())["paper"]
    assert doc["loss"] == pytest.approx(expected.value) and doc["cells"] == 5
    assert doc["within_2x"] == 3  # SPACE's rate, its T_cov and Δ; frontier is 10x, MMPF 26x under
    text = (tmp_path / "rep" / "table1.md").read_text()
    assert "| 64 | 0.460 / 0.046 | 0.000 / 0.013 | -- | -- | 0.003 / 0.003 | 880 / 870 | +10% / +2% | 800 / 853 |" \
        in text, "frontier's coverage time is SPACE's over 1 + Δ/100, here and in the paper"
    assert f"RMS log-ratio **{expected.rms:.2f}** over 5 cells" in text
    factor = math.exp((math.log(0.46 / 0.046) + math.log(0.0005 / 0.013) + math.log(0.003 / 0.003)) / 3)
    assert doc["rate_bias"]["HouseExpo"]["factor"] == pytest.approx(factor) and doc["rate_bias"]["HouseExpo"]["cells"] == 3
    assert f"contact rates at N >= 64 {factor:.3g} times the paper's as a geometric mean" in text
    assert f"the datasets' rate factors alone keep it at or above {doc['bias_bound']:.2f}" in text


def test_morris_effects_of_a_known_function():
    from space_ti.sweep.bounds import resolve
    from space_ti.sweep.sensitivity import analyse, design

    box = resolve(None, "w_n,w_e,alloc_clusters")
    x = design(box, 4, 4, seed=3)
    assert x.shape == (4 * 4, 3)
    assert set(np.unique(x[:, 2])) <= {4.0, 8.0, 12.0, 16.0}, "a whole-numbered parameter's levels are whole"
    assert np.array_equal(x, design(box, 4, 4, seed=3)), "the design is a function of its seed"
    # y = 2 w_n over its range (1..8), nothing of w_e, and only in one dataset a step in alloc_clusters.
    values = [{"A": {"gain": 2 * r[0], "delta": float(r[2] > 10)}} for r in x]
    effects = {(e.quantity, e.parameter): e for e in analyse(box, x, values, 4, seed=3)}
    assert effects["gain", "w_n"].mu_star == pytest.approx(2 * 7)
    assert effects["gain", "w_n"].sigma == pytest.approx(0, abs=1e-9)
    assert effects["gain", "w_e"].mu_star == pytest.approx(0, abs=1e-9)
    assert effects["delta", "alloc_clusters"].mu_star > 0 and effects["delta", "w_n"].mu_star == 0
    assert ("t_cov_16", "w_n") not in effects, "a quantity no point has gets no row"


def test_the_claims_map_finds_the_parameter_a_claim_breaks_along():
    from space_ti.sweep.claims_map import PointClaims, summarise

    points = [PointClaims("db", f"p{i}", {"w_n": w, "w_e": e}, {"1": w > 4, "2": None})
              for i, (w, e) in enumerate([(1, 0), (2, 1), (6, 0), (8, 1), (7, 0.5)])]
    by = {s.claim: s for s in summarise(points)}
    assert by["1"].points == 5 and by["1"].holds == pytest.approx(3 / 5)
    assert by["1"].along["w_n"] == pytest.approx(1.0), "holds exactly in the upper half of w_n"
    assert by["1"].halves["w_n"] == (0, 2, 3, 3)
    assert abs(by["1"].along["w_e"]) < 1
    assert by["2"].points == 0 and math.isnan(by["2"].holds), "undecided points do not count"


def test_the_claims_map_says_how_near_the_points_came_to_a_claim_that_holds_nowhere():
    from space_ti.sweep.claims import MEASURES, Claim
    from space_ti.sweep.claims_map import PointClaims, summarise

    gain = MEASURES["2"]
    checks = [{"dataset": "A", "N": n, "holds": False, "gain": g, "p": 1e-4} for n, g in ((64, 40.0), (128, 3.0),
                                                                                         (256, None))]
    assert gain.worst(Claim("2", "", False, checks)) == 40.0, "40 is farther above 17.1 than 3 is below 4, as ratios"
    assert gain.worst(Claim("2", "", None, [])) is None
    assert MEASURES["4"].worst(Claim("4", "", False, [{"dataset": "A", "N": 16, "delta_t_cov_pct": -30.0},
                                                      {"dataset": "A", "N": 64, "delta_t_cov_pct": -6.0}])) == 6.0, \
        "the small-swarm check of claim 4 asks the sign, not the size of Δ"
    points = [PointClaims("db", name, {"w_n": w}, {"2": False}, {"2": g})
              for name, w, g in (("p0", 1, 1.5), ("p1", 4, 3.2), ("p2", 8, 30.0), ("p3", 2, None))]
    s = summarise(points)[1]
    assert s.claim == "2" and s.nearest == (3.2, "p1") and s.worst_range == (1.5, 30.0)


def test_the_trade_off_puts_a_point_in_the_box_only_where_both_claims_hold():
    from space_ti.sweep.claims_map import PointClaims, tradeoff

    points = [PointClaims("db", name, {}, {}, worst) for name, worst in (
        ("both", {"4": 1.5, "5": 2.0}), ("slow", {"4": 6.0, "5": 2.0}), ("unsafe", {"4": 0.5, "5": 1.1}),
        ("no delta", {"5": 2.0}), ("no ratio", {"4": 1.0, "5": None}))]
    assert tradeoff(points, "4", "5") == [("db", "both", 1.5, 2.0, True), ("db", "slow", 6.0, 2.0, False),
                                          ("db", "unsafe", 0.5, 1.1, False)]
    travel = [PointClaims("db", name, {}, {}, worst) for name, worst in (
        ("both", {"7": 0.04, "2": 5.0}), ("long paths", {"7": 0.09, "2": 5.0}), ("no gain", {"7": 0.02, "2": 1.2}))]
    assert tradeoff(travel, "7", "2") == [("db", "both", 0.04, 5.0, True), ("db", "long paths", 0.09, 5.0, False),
                                          ("db", "no gain", 0.02, 1.2, False)]


def test_the_path_split_gives_claim_7s_spread_beside_its_two_factors_per_dataset_and_n():
    from space_ti.sweep.claims_map import PointClaims, path_markdown, path_split

    def check(n, spread, t_cov, distance, longest, dataset="A"):
        return {"dataset": dataset, "N": n, "spread": spread, "t_cov_spread": t_cov, "distance_spread": distance,
                "longest": longest}

    points = [PointClaims("db", "p0", {}, {}, paths=(check(16, 0.03, 0.02, 0.01, "alloc"),
                                                     check(256, 0.09, 0.01, 0.08, "frontier"))),
              PointClaims("db", "p1", {}, {}, paths=(check(16, 0.06, 0.05, 0.02, "frontier"),
                                                     check(256, 0.07, 0.02, None, "frontier"))),
              PointClaims("db", "p2", {}, {}, paths=(check(256, 0.12, 0.03, 0.10, "mmpf"),))]
    n16, n256 = path_split(points)
    assert (n16.N, n16.points, n16.within, n16.spread) == (16, 2, 1, (0.03, "p0", pytest.approx(0.045)))
    assert n16.t_cov == (0.02, pytest.approx(0.035)) and n16.distance == (0.01, pytest.approx(0.015))
    assert n256.within == 0 and n256.spread == (0.07, "p1", 0.09)
    assert n256.distance == (0.08, pytest.approx(0.09)), "a point without the distance leaves it out of that column"
    assert n256.longest == {"frontier": 2, "mmpf": 1}
    text = path_markdown([n16, n256], {"db": "db: 3 points"})
    assert "| A | 256 | 3 | 0 | 7.0 % at p1 | 9.0 % | 1.0 / 2.0 % | 8.0 / 9.0 % | frontier 2, mmpf 1 |" in text


def test_the_coverage_fall_sets_each_methods_fall_from_the_smallest_swarm_beside_table_ones(tmp_path):
    from space_ti.sweep.claims_map import PointClaims, coverage_fall, coverage_markdown
    from space_ti.sweep.table1 import read_paper

    points = [PointClaims("db", "p0", {}, {}, t_cov=(("A", 16, 2000.0, 1800.0), ("A", 64, 1000.0, 1200.0))),
              PointClaims("db", "p1", {}, {}, t_cov=(("A", 16, 1500.0, 1650.0), ("A", 64, 1200.0, 1100.0),
                                                    ("A", 256, 1000.0, 1000.0))),
              PointClaims("db", "p2", {}, {}, t_cov=(("A", 64, 900.0, 900.0), ("A", 256, 450.0, 600.0)))]
    (tmp_path / "table1.csv").write_text(
        "dataset,robots,frontier,mmpf,alloc,lane,space,space_t_cov_ticks,space_delta_t_cov_percent\n"
        "A,16,0,0,0,0,0,1500,-25\nA,64,0,0,0,0,0,1000,25\n")
    falls = coverage_fall(points, read_paper(tmp_path / "table1.csv"))
    assert [(c.small, c.N, c.points) for c in falls] == [(16, 64, 2), (16, 256, 1), (64, 256, 1)], \
        "each point falls from its own smallest swarm"
    to64, to256, from64 = falls
    assert to64.frontier == (1.25, pytest.approx(1.625), 2.0, "p0")
    assert to64.space == (1.5, 1.5, 1.5, "p1") and to256.space[:3] == (1.65, 1.65, 1.65)
    assert to64.delta == (pytest.approx(-10.0), pytest.approx(0.0), pytest.approx(10.0), "p0"), \
        "Δ at N = 16, the point of the lowest"
    assert to64.paper == (pytest.approx(2000 / 800), pytest.approx(1.5), pytest.approx(-25.0)), \
        "Table I's frontier is SPACE over 1 + Δ/100: 2000 ticks at 16, 800 at 64"
    assert to256.paper is None and from64.frontier[:3] == (2.0, 2.0, 2.0), "no Table I row at N = 256"
    assert coverage_fall(points)[0].paper is None
    text = coverage_markdown(falls, {"db": "db: 3 points"})
    assert "| A | 16 | 64 | 2 | 1.25 / 1.62 / 2.00 | p0 | 1.50 / 1.50 / 1.50 | -10.0 / +0.0 / +10.0 % | p0 | " \
           "2.50, 1.50, -25 % |" in text, text


def test_the_table_one_summary_finds_whether_the_datasets_rate_factors_come_within_2x_together():
    from space_ti.sweep.claims_map import PointClaims, table1_summary

    ln = math.log
    points = [PointClaims("db", name, {}, {}, {}, t1) for name, t1 in (
        ("homes high", {"rms": 1.5, "bound": 1.2, "bias": {"HouseExpo": ln(30.0), "KTH": ln(1.5)}}),
        ("floors low", {"rms": 1.1, "bound": 0.9, "bias": {"HouseExpo": ln(1.2), "KTH": ln(0.1)}}),
        ("near", {"rms": 0.9, "bound": 0.5, "bias": {"HouseExpo": ln(2.5), "KTH": ln(0.7)}}),
        ("one dataset", {"rms": 0.4, "bound": 0.1, "bias": {"HouseExpo": ln(1.1)}}),
        ("undefined", None))]
    s, = table1_summary(points)
    assert (s.points, s.within, s.nearest) == (4, 1, (0.4, "one dataset"))
    assert s.bound == (0.5, "near"), "only points with both datasets' congested rates bound the RMS"
    assert s.together == (pytest.approx(2.5), "near") and s.both_within == 0
    assert s.factors == {"HouseExpo": (pytest.approx(1.2), pytest.approx(30.0)),
                         "KTH": (pytest.approx(0.1), pytest.approx(1.5))}
    inside = PointClaims("db", "inside", {}, {}, {}, {"rms": 0.6, "bound": 0.3,
                                                       "bias": {"HouseExpo": ln(1.9), "KTH": ln(0.55)}})
    s, = table1_summary(points + [inside])
    assert s.both_within == 1 and s.together == (pytest.approx(1.9), "inside") and s.within == 2


@pytest.mark.parametrize("command, args, match", [
    ("sensitivity", ["--bound", "nope=0:1"], "--bound nope: not a parameter of the box"),
    ("calibrate", ["--bound", "nope=0:1"], "--bound nope: not a parameter of the box"),
    ("sensitivity", ["--bound", "w_n=8:2"], "the lower bound must be below the upper"),
    ("calibrate", ["--bound", "gamma_rho=0.5:1.2"], "parameter gamma_rho: 1.2 is outside"),
    ("sensitivity", ["--bound", "alloc_clusters=4.5:16"], "takes whole numbers"),
    ("calibrate", ["--bound", "w_n=1-8"], "expected NAME=LO:HI"),
    ("sensitivity", ["--bound", "d_n=0.3:0.7", "--bound", "rab_range=0.65:1.5"],
     "d_n up to 0.7 m exceeds rab_range down to 0.65 m"),
    ("calibrate", ["--params", "w_n,bogus"], "'bogus' is not a parameter of the box"),
    ("calibrate", ["--claims", "7"], "--claims goes with --target claims"),
    ("calibrate", ["--target", "claims", "--claims", "1,8"], "unknown claim 8 (the claims are 1, 2, 3, 4, 5, 6, 7)"),
    ("calibrate", ["--target", "claims", "--claims", "8,"], "claim list '8,' has an empty entry"),
    ("calibrate", ["--target", "claims", "--claims", "7,7"], "claim list '7,7' names a claim twice"),
])
def test_bad_bounds_are_one_line_errors(tmp_path, command, args, match):
    extra = ["--config-out", tmp_path / "c.toml"] if command == "calibrate" else []
    res = cli(command, *args, *extra, "-o", tmp_path / "out", cwd=tmp_path)
    one_line_error(res, match)
    assert not (tmp_path / "out").exists() and not (tmp_path / "c.toml").exists(), \
        "nothing is written before the input is checked"


def _counted_trials(study: Path) -> list[tuple[int, str]]:
    con = sqlite3.connect(study)
    try:
        return sorted(con.execute("SELECT number, state FROM trials"))
    finally:
        con.close()


def test_a_killed_calibration_resumes_with_its_stored_trials(tmp_path):
    """Kill the calibration when it reports its first stored trial; the rerun keeps that trial, re-asks any
    trial the kill interrupted, and goes on to the trial count asked for."""
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "table1.csv").write_text(PAPER)
    args = [sys.executable, "-m", "space_ti.cli", "calibrate", "--preset", "tiny.toml", "--paper", "table1.csv",
            "--params", "w_n,d_n", "--seeds", "1", "--trials", "3", "-o", "cal", "--config-out", "calibrated.toml", "--workers", "1",
            "--quiet"]
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        first = next(line for line in proc.stdout if line.startswith("trial "))
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    assert first.startswith("trial 0 (the defaults): loss ")
    assert not (tmp_path / "calibrated.toml").exists()
    before = _counted_trials(tmp_path / "cal" / "study.sqlite")
    assert ("COMPLETE" in {s for _, s in before}) and len([s for _, s in before if s == "COMPLETE"]) < 3

    res = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    stored = sum(s == "COMPLETE" for _, s in before)
    assert f"{stored} of 3 trials already stored" in res.stdout
    numbers = [int(line.split()[1].rstrip(":")) for line in res.stdout.splitlines() if line.startswith("trial ")]
    assert numbers and min(numbers) >= stored, "no stored trial is run again"
    after = _counted_trials(tmp_path / "cal" / "study.sqlite")
    assert sum(s == "COMPLETE" for _, s in after) == 3
    assert [t for t in after if t in before and t[1] == "COMPLETE"] == [t for t in before if t[1] == "COMPLETE"]
    text = (tmp_path / "calibrated.toml").read_text()
    for needed in ("# train loss ", "# test loss ", "# training maps:", "#   HouseExpo: procedural:1", "# commit: ",
                   "\n[sim]\n", "\nw_n = ", "\nd_n = "):
        assert needed in text, text
    from space_ti.config import load_config

    assert 1.0 <= load_config(tmp_path / "calibrated.toml").w_n <= 8.0

    from space_ti.sweep.claims_map import OUTPUTS

    db = tmp_path / "cal" / "runs.sqlite"
    res = cli("claims-map", db, "-o", tmp_path / "map", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert all((tmp_path / "map" / name).is_file() for name in OUTPUTS)
    assert "runs.sqlite: 3 points\n" in (tmp_path / "map" / "claims_map.md").read_text(), \
        "the trials, not the test half"
    from space_ti.sweep.claims_map import TABLE1_OUTPUTS

    res = cli("claims-map", db, "--paper", "table1.csv", "-o", tmp_path / "map1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert all((tmp_path / "map1" / name).is_file() for name in OUTPUTS + TABLE1_OUTPUTS)
    assert "points within 2x on average; lowest RMS log-ratio " in res.stdout
    assert "runs.sqlite: 3 points | " in (tmp_path / "map1" / "claims_map.md").read_text()
    res = cli("claims-map", db, "--paper", "nope.csv", "-o", tmp_path / "map2", cwd=tmp_path)
    one_line_error(res, "nope.csv: no such file")
    assert not (tmp_path / "map2").exists()
    con = sqlite3.connect(db)
    with con:  # a killed trial asked again: the same parameters and runs under a second name
        con.execute("INSERT INTO points SELECT 'trial-0099', role, params FROM points WHERE point = 'trial-0001'")
        con.execute("INSERT INTO point_runs SELECT 'trial-0099', key FROM point_runs WHERE point = 'trial-0001'")
    res = cli("claims-map", db, "-o", tmp_path / "map", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "runs.sqlite: 3 points\n" in (tmp_path / "map" / "claims_map.md").read_text(), "a configuration counts once"
    with con:
        con.execute("DELETE FROM runs WHERE key = (SELECT key FROM point_runs WHERE point = 'trial-0002' LIMIT 1)")
    con.close()
    res = cli("claims-map", db, "-o", tmp_path / "map", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "runs.sqlite: 2 points (1 point left out: not all runs stored and ok)" in \
        (tmp_path / "map" / "claims_map.md").read_text(), "a trial with a run missing says nothing whole"

    from space_ti.sweep.points import stored_points

    res = cli("point-config", db, "trial-0001", "-o", tmp_path / "t1.toml", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    params = next(p for name, _, p in stored_points(db) if name == "trial-0001")
    config = load_config(tmp_path / "t1.toml")
    assert set(params) == {"w_n", "d_n"} and all(getattr(config, k) == v for k, v in params.items())
    res = cli("point-config", db, "trial-0042", "-o", tmp_path / "t42.toml", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "no point 'trial-0042'" in res.stderr
    assert not (tmp_path / "t42.toml").exists()


def test_a_fit_of_the_test_half_is_scored_on_the_training_half(tmp_path):
    """--fit-half test swaps the halves' roles (a second fold), and its study is not resumed as the first fold's."""
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "table1.csv").write_text(PAPER)
    args = ["calibrate", "--preset", "tiny.toml", "--paper", "table1.csv", "--params", "w_n", "--seeds", "1",
            "--trials", "1", "--workers", "1", "--quiet", "-o", "fold2", "--config-out", "fold2.toml"]
    res = cli(*args, "--fit-half", "test", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "fold2.toml").read_text()
    assert "# training maps:\n#   HouseExpo: procedural:2\n# test maps:\n#   HouseExpo: procedural:1\n" in text, text
    assert '"half": "test"' in text, text
    one_line_error(cli(*args, cwd=tmp_path), "holds a calibration with another box, sample, seed, target")
    assert (tmp_path / "fold2.toml").read_text() == text, "a refused calibration leaves the written file alone"


def test_a_claims_search_writes_its_best_point_into_its_folder_and_starts_from_given_points(tmp_path):
    """--target claims on a sample too small to decide any claim: every trial misses by the cap, so the mechanics
    show alone: the --start point is asked right after the defaults, the best set goes to best.toml in the
    output folder, and the folder of a claims search is not resumed as a Table I calibration."""
    from space_ti.sweep.calibrate import write_calibrated
    from space_ti.sweep.claims import MISS_CAP

    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "table1.csv").write_text(PAPER)
    write_calibrated(tmp_path / "near.toml", {"w_n": 7.5, "d_n": 0.35}, ["a point a screen found"])
    args = ["calibrate", "--target", "claims", "--preset", "tiny.toml", "--paper", "table1.csv", "--params", "w_n,d_n",
            "--seeds", "1", "--trials", "2", "--start", "near.toml", "-o", "search", "--workers", "1", "--quiet"]
    res = cli(*args, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stdout.splitlines() if line.startswith("trial ")]
    assert [line.split(":")[0] for line in lines] == ["trial 0 (the defaults)", "trial 1"]
    assert all(f": loss {MISS_CAP ** 2:.4f} (claims miss, RMS " in line and "holding: none; Table I loss " in line
               for line in lines), lines
    text = (tmp_path / "search" / "best.toml").read_text()
    assert "# space-ti calibrate --target claims:" in text and "(claims miss, RMS " in text, text
    assert not (tmp_path / "scenes").exists()
    with sqlite3.connect(tmp_path / "search" / "study.sqlite") as con:
        params = dict(con.execute("SELECT param_name, param_value FROM trial_params JOIN trials USING (trial_id) "
                                  "WHERE number = 1"))
    assert params == {"w_n": 7.5, "d_n": 0.35}
    table1 = [a for a in args if a not in ("--target", "claims")] + ["--config-out", "c.toml"]
    one_line_error(cli(*table1, cwd=tmp_path), "holds a calibration with another box, sample, seed, target")
    one_line_error(cli(*args, "--claims", "7", cwd=tmp_path), "holds a calibration with another box, sample, seed, "
                   "target, claims")
    res = cli(*args, "--claims", "7,6,5,4,3,2,1", cwd=tmp_path)
    assert res.returncode == 0 and "2 of 2 trials already stored" in res.stdout, "all seven listed is the plain search"
    res = cli(*args[:-5], "--trials", "1", "--claims", "7", "-o", "s7", "--workers", "1", "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert f"trial 0 (the defaults): loss {MISS_CAP ** 2:.4f} (claim 7 miss, RMS " in res.stdout, res.stdout
    text = (tmp_path / "s7" / "best.toml").read_text()
    assert "# space-ti calibrate --target claims --claims 7: the set of" in text, text
    assert "# claim 7 hold on the training maps; use it with --config" in text, text
    write_calibrated(tmp_path / "far.toml", {"w_n": 9.0}, [])
    far = [a if a != "near.toml" else "far.toml" for a in args[:-5]] + ["-o", "other"]
    one_line_error(cli(*far, cwd=tmp_path),
                   "far.toml: w_n = 9 is outside the box (1 to 8)")
    assert not (tmp_path / "other").exists()


def test_the_calibrated_file_is_used_by_run_sweep_and_reproduce(tmp_path, monkeypatch):
    from space_ti.cli import main
    from space_ti.commands import reproduce
    from space_ti.sweep.calibrate import write_calibrated

    cal = tmp_path / "calibrated.toml"
    write_calibrated(cal, {"w_n": 2.5, "alloc_clusters": 12.0}, ["train loss 1.0", "a comment"])
    (tmp_path / "tiny.toml").write_text(TINY)

    res = cli("run", "--procedural", "1", "--robots", "16", "--config", cal, "--set", "max_time=3", "--out",
              tmp_path / "run.json")
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "run.json").read_text())["config"]["w_n"] == 2.5

    res = cli("sweep", tmp_path / "tiny.toml", "--config", cal, "--db", tmp_path / "s.sqlite", "--workers", "1",
              "--quiet")
    assert res.returncode == 0, res.stderr
    with Store(tmp_path / "s.sqlite") as store:
        configs = [json.loads(r["config"]) for r in store.rows()]
    assert len(configs) == 4
    assert {(c["w_n"], c["alloc_clusters"], c["max_time"]) for c in configs} == {(2.5, 12.0, 12.0)}, \
        "the file's parameters over the preset's own [sim] table"

    monkeypatch.setattr(reproduce, "PAPER_PRESETS", (str(tmp_path / "tiny.toml"),))
    assert main(["reproduce", "--config", str(cal), "-o", str(tmp_path / "rep"), "--workers", "1", "--quiet",
                 "--where", "map=procedural:1"]) == 0
    with Store(tmp_path / "rep" / "results.sqlite") as store:
        assert {json.loads(r["config"])["w_n"] for r in store.rows()} == {2.5}

    (tmp_path / "homes.toml").write_text(TINY.replace('"procedural:1", "procedural:2"', '"procedural:3"'))
    assert main(["reproduce", "--homes", str(tmp_path / "homes.toml"), "-o", str(tmp_path / "rep3"), "--workers", "1",
                 "--quiet"]) == 0
    with Store(tmp_path / "rep3" / "results.sqlite") as store:
        assert {r["map_spec"] for r in store.rows()} == {"procedural:3"}, "--homes replaces the homes' preset"


def test_a_parameter_file_in_scenes_is_not_a_sweep_preset():
    from space_ti.presets import kind_of

    assert kind_of({"sim": {"w_n": 2.0}}) == "config"
    assert kind_of({"maps": ["procedural:1"], "sim": {}}) == "sweep"
    assert kind_of({"figure": {}, "sim": {}}) == "figure"


def test_bad_calibrated_parameters_are_refused_before_writing(tmp_path):
    from space_ti.sweep.calibrate import write_calibrated

    with pytest.raises(SpaceError, match="gamma_e"):
        write_calibrated(tmp_path / "c.toml", {"gamma_e": 2.0}, [])
    assert not (tmp_path / "c.toml").exists()


def test_the_readme_states_the_box_of_the_code():
    from space_ti.sweep.bounds import BOUNDS, table_lines

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "\n".join(table_lines(list(BOUNDS))) in readme, "the README's box table is table_lines(BOUNDS)"


@pytest.mark.parametrize("name", ["calibrated", "nearest-claims", "nearest-table1", "nearest-table1-pheromone",
                                  "nearest-table1-sparse-start", "nearest-table1-density",
                                  "nearest-table1-mid-density", "nearest-table1-mid-density-short-memory"])
def test_the_shipped_parameter_sets_load_and_lie_in_the_box(name):
    """The sets the README reproduces with are `--config` files inside the plausible box, not presets."""
    from space_ti.config import load_config
    from space_ti.presets import presets
    from space_ti.sweep.bounds import BOUNDS

    path = Path(__file__).resolve().parents[1] / "scenes" / f"{name}.toml"
    cfg = load_config(path)
    assert all(b.lo <= getattr(cfg, b.name) <= b.hi for b in BOUNDS)
    assert name not in presets("sweep") and name not in presets("figure")
