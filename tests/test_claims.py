"""The paper's claims on hand-built aggregate tables: each can be made to hold, to fail and to be undecided."""

from __future__ import annotations

import copy
import math

import pytest

from space_ti.sweep.claims import FIVE, check_claims, claim_lines, verdict

# Table I of the paper (contact rates of the five, SPACE's T_cov, Δ, gain), with the other methods' coverage
# times above SPACE's, lane's too: on the floors lane is safer than SPACE but slower.
PAPER = {
    "HouseExpo": [(16, (0.0, 0.0, 0.0, 0.0, 0.0), 1565, -38, None), (32, (0.002, 0.0, 0.0, 0.0, 0.0), 1028, -3, None),
                  (64, (0.046, 0.013, 0.008, 0.004, 0.003), 870, 2, 17.1),
                  (128, (0.477, 0.110, 0.102, 0.060, 0.044), 747, 1, 10.7),
                  (256, (3.501, 0.932, 0.932, 0.551, 0.435), 654, 2, 8.1)],
    "KTH": [(16, (0.001, 0.0, 0.001, 0.0, 0.0), 5113, -3, None),
            (32, (0.018, 0.006, 0.003, 0.002, 0.001), 4415, 2, None),
            (64, (0.181, 0.046, 0.040, 0.021, 0.026), 3972, 2, 6.8),
            (128, (0.953, 0.353, 0.332, 0.217, 0.215), 3648, 1, 4.4),
            (256, (3.855, 1.439, 1.464, 0.901, 0.954), 3481, 2, 4.0)],
}


def cell(rate, t_cov, path=2.0):
    return {"contact_rate": {"mean": rate}, "t_cov": {"mean": t_cov}, "path_per_area": {"mean": path}}


def paper_doc() -> dict:
    doc = {"datasets": []}
    for name, rows in PAPER.items():
        entry = {"dataset": name, "rows": []}
        for n, rates, t_space, delta, gain in rows:
            methods = {m: cell(r, t_space if m == "space" else t_space * 1.05) for m, r in zip(FIVE, rates)}
            methods["frontier"]["t_cov"]["mean"] = t_space / (1 + delta / 100)
            methods["random"] = cell(0.0, 3 * t_space, 6.0)          # not among the five: never decides
            entry["rows"].append({"N": n, "methods": methods, "space_vs_frontier": {
                "gain": gain, "p": 1e-6, "no_more_contacts": 0.95, "pairs_with_contact": 40,
                "delta_t_cov_pct": float(delta)}})
        doc["datasets"].append(entry)
    return doc


def row(doc, name, n):
    ds = next(d for d in doc["datasets"] if d["dataset"] == name)
    return next(r for r in ds["rows"] if r["N"] == n)


def holds(doc) -> dict:
    return {c.id: c.holds for c in check_claims(doc)}


def test_paper_table_meets_every_claim():
    claims = check_claims(paper_doc())
    assert [c.id for c in claims] == list("1234567")
    assert all(c.holds is True for c in claims), claim_lines(claims)
    one = claims[0]
    kth64 = next(c for c in one.checks if c["dataset"] == "KTH" and c["N"] == 64)
    assert kth64["dominated_by"] == [] and kth64["contact_rate"]["lane"] < kth64["contact_rate"]["space"]
    # Claims 2, 3, 5 and 6 look at N >= 64 on both datasets, claim 7 at every N, claim 4 adds HouseExpo N = 16.
    assert [(c["dataset"], c["N"]) for c in claims[1].checks] == [(d, n) for d in PAPER for n in (64, 128, 256)]
    assert len(claims[6].checks) == 10 and len(claims[3].checks) == 7


def fail(mutate):
    doc = paper_doc()
    mutate(doc)
    return holds(doc)


def set_rate(doc, name, n, m, v):
    row(doc, name, n)["methods"][m]["contact_rate"]["mean"] = v


def set_cmp(doc, name, n, key, v):
    row(doc, name, n)["space_vs_frontier"][key] = v


@pytest.mark.parametrize("cid, mutate", [
    ("1", lambda d: set_rate(d, "HouseExpo", 128, "lane", 0.040)),               # lane below SPACE on the homes
    ("1", lambda d: row(d, "KTH", 256)["methods"]["lane"]["t_cov"].update(mean=3000.0)),  # lane faster and safer
    ("2", lambda d: set_cmp(d, "KTH", 256, "gain", 3.9)),
    ("2", lambda d: set_cmp(d, "HouseExpo", 64, "gain", 17.5)),
    ("2", lambda d: set_cmp(d, "KTH", 128, "p", 0.002)),
    ("3", lambda d: set_cmp(d, "HouseExpo", 256, "no_more_contacts", 0.89)),
    ("4", lambda d: set_cmp(d, "KTH", 64, "delta_t_cov_pct", 2.1)),
    ("4", lambda d: set_cmp(d, "HouseExpo", 128, "delta_t_cov_pct", -2.5)),
    ("4", lambda d: set_cmp(d, "HouseExpo", 16, "delta_t_cov_pct", 0.0)),         # not faster at N = 16
    ("5", lambda d: set_rate(d, "KTH", 256, "mmpf", 1.40)),                       # 1.47x
    ("5", lambda d: set_rate(d, "HouseExpo", 64, "mmpf", 0.016)),                 # 5.3x
    ("6", lambda d: set_rate(d, "KTH", 64, "alloc", 0.181)),                      # MinPos only as safe as frontier
    ("7", lambda d: row(d, "KTH", 16)["methods"]["mmpf"]["path_per_area"].update(mean=2.11)),
])
def test_each_claim_can_fail(cid, mutate):
    got = fail(mutate)
    assert got[cid] is False and all(v is True for k, v in got.items() if k != cid), got


def test_claim_7_splits_the_path_spread_into_coverage_time_and_distance_a_tick():
    """Path per covered area is N x T_cov x distance a robot moves in a tick / area: claim 7's check gives the
    spread of each factor over the five, so a failure says which one makes it; without the distance, only T_cov's."""
    doc = paper_doc()
    check = next(c for c in check_claims(doc)[6].checks if c["dataset"] == "HouseExpo" and c["N"] == 256)
    # SPACE 654 ticks, frontier 2 % faster, the others 5 % slower than SPACE.
    assert check["t_cov_spread"] == pytest.approx(1.05 * 1.02 - 1, rel=1e-12) and "distance_spread" not in check
    for m, d in zip(FIVE, (0.0112, 0.0105, 0.0104, 0.0103, 0.0104)):
        row(doc, "HouseExpo", 256)["methods"][m]["distance_per_tick"] = {"mean": d}
    check = next(c for c in check_claims(doc)[6].checks if c["dataset"] == "HouseExpo" and c["N"] == 256)
    assert check["distance_spread"] == pytest.approx((0.0112 - 0.0103) / 0.0103, rel=1e-12)
    assert check["holds"] is True, "the verdict is the path's spread alone"


def test_random_walk_never_decides():
    def best_random(d):
        for name in PAPER:
            for n in (64, 128, 256):
                set_rate(d, name, n, "random", 0.0)
                row(d, name, n)["methods"]["random"]["t_cov"]["mean"] = 1.0
    assert all(v is True for v in fail(best_random).values())


def test_undecided_without_the_cells_a_claim_needs():
    doc = paper_doc()
    for ds in doc["datasets"]:
        ds["rows"] = [r for r in ds["rows"] if r["N"] < 64]
    got = holds(doc)
    assert all(got[c] is None for c in "123456") and got["7"] is True
    assert "    KTH: undecided; no N >= 64 in the report" in claim_lines(check_claims(doc))
    # Without one of the five the homes' ranking cannot be decided; a failing part still decides the claim.
    doc = paper_doc()
    del row(doc, "HouseExpo", 128)["methods"]["alloc"]
    assert holds(doc)["1"] is None and holds(doc)["6"] is None
    set_rate(doc, "KTH", 64, "alloc", 1.0)
    assert holds(doc)["6"] is False
    # SPACE without contacts: no gain and no MMPF ratio to judge.
    doc = paper_doc()
    set_cmp(doc, "KTH", 64, "gain", None)
    set_rate(doc, "KTH", 64, "space", 0.0)
    got = holds(doc)
    assert got["2"] is None and got["5"] is None
    # Only the homes: claim 1's floors part and nothing else is missing.
    doc = paper_doc()
    doc["datasets"] = doc["datasets"][:1]
    got = holds(doc)
    assert got["1"] is None and all(got[c] is True for c in "234567")


def test_verdict_and_lines():
    assert verdict([]) is None and verdict([{"holds": True}, {"holds": None}]) is None
    assert verdict([{"holds": None}, {"holds": False}]) is False and verdict([{"holds": True}]) is True
    doc = paper_doc()
    set_cmp(doc, "KTH", 256, "gain", 3.9)
    lines = claim_lines(check_claims(doc))
    assert lines[0].startswith("(1) holds: On the HouseExpo homes SPACE has the lowest contact rate")
    assert any(line.startswith("(2) FAILS: ") for line in lines)
    assert "    KTH N=256: FAILS; gain 3.9, p 1e-06" in lines


def test_claims_of_a_built_report_are_json_ready():
    """check_claims works on `build` output as is; values it cannot use come out as None, never NaN."""
    import json

    from space_ti.sweep.report import build

    from test_report import fixed_rows

    claims = check_claims(build(fixed_rows()))
    text = json.dumps([c.as_dict() for c in claims], allow_nan=False)
    # Dataset "Homes" at N = 16 and 64 with frontier, MMPF and SPACE: gain 5.5x but p = 0.018, Δ = +2.8 %.
    assert [c.holds for c in claims] == [None, False, True, False, True, None, None] and "Homes" in text
    assert "    HouseExpo: undecided; not in the report" in claim_lines(claims)
    assert not any(isinstance(v, float) and math.isnan(v) for c in claims for chk in c.checks for v in chk.values())
    assert copy.deepcopy(claims) == claims


def test_the_claims_miss_is_zero_where_every_claim_holds_and_counts_misses_as_log_factors():
    from space_ti.sweep.claims import MISS_CAP, claims_miss

    got = claims_miss(check_claims(paper_doc()))
    assert got.value == 0.0 and got.holding == list("1234567")
    doc = paper_doc()
    set_cmp(doc, "KTH", 64, "delta_t_cov_pct", 4.0)            # twice claim 4's 2 %
    set_rate(doc, "KTH", 256, "mmpf", 0.954 * 0.75)           # MMPF / SPACE 0.75: half of claim 5's 1.5
    set_cmp(doc, "HouseExpo", 64, "gain", 17.1 * 4)           # four times the top of claim 2's range
    got = claims_miss(check_claims(doc))
    ln2 = math.log(2.0)
    assert got.misses == pytest.approx({"1": 0.0, "2": 2 * ln2, "3": 0.0, "4": ln2, "5": ln2, "6": 0.0, "7": 0.0})
    assert got.value == pytest.approx((4 + 1 + 1) * ln2 ** 2 / 7) and got.rms == pytest.approx(math.sqrt(got.value))
    assert got.holding == ["1", "3", "6", "7"]
    # A part the deciding number leaves out fails the claim, not the miss; the verdict keeps it.
    doc = paper_doc()
    set_cmp(doc, "KTH", 128, "p", 0.002)
    got = claims_miss(check_claims(doc))
    assert got.holds["2"] is False and got.misses["2"] == 0.0
    # No number to measure: a full miss; so is a share of zero, and a miss beyond the cap is the cap.
    doc = paper_doc()
    for ds in doc["datasets"]:
        ds["rows"] = [r for r in ds["rows"] if r["N"] < 64]
    got = claims_miss(check_claims(doc))
    assert all(got.misses[c] == MISS_CAP for c in "123456") and got.misses["7"] == 0.0
    doc = paper_doc()
    set_cmp(doc, "KTH", 64, "no_more_contacts", 0.0)
    set_cmp(doc, "KTH", 128, "gain", 17.1 * 1e5)
    got = claims_miss(check_claims(doc))
    assert got.misses["3"] == MISS_CAP and got.misses["2"] == MISS_CAP


def test_a_miss_over_some_claims_is_their_mean_and_keeps_every_claims_verdict():
    from space_ti.sweep.claims import claim_ids, claims_miss

    doc = paper_doc()
    set_cmp(doc, "KTH", 64, "delta_t_cov_pct", 4.0)            # claim 4 missed by a factor of 2
    set_cmp(doc, "HouseExpo", 64, "gain", 17.1 * 4)           # claim 2 by a factor of 4
    claims = check_claims(doc)
    ln2 = math.log(2.0)
    assert claim_ids("4,2") == ("2", "4")
    some = claims_miss(claims, claim_ids("4,2"))
    assert some.value == pytest.approx((4 + 1) * ln2 ** 2 / 2) and some.name == "claims 2, 4 miss"
    one = claims_miss(claims, ("7",))
    assert one.value == 0.0 and one.name == "claim 7 miss"
    every = claims_miss(claims)
    assert every.value == pytest.approx(5 * ln2 ** 2 / 7) and every.name == "claims miss"
    assert one.misses == some.misses == every.misses and one.holds == every.holds
    assert one.holding == ["1", "3", "5", "6", "7"]
    assert some.text().startswith("claims 2, 4 miss 1.201 (RMS 1.096; per claim (1) 0.00, (2) 1.39")
