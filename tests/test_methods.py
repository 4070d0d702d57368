"""Each baseline method's defining behaviour, and that every method explores a procedural map to the target.

Taichi compiles the tick kernel per (state shape, method), so the tests share a few shapes: one small
procedural building at 16 robots for the whole-run tests, a fork map and a corridor at 2 robots.
No `from __future__ import annotations` here: the test method below has Taichi functions.
"""

import collections

import cv2
import numpy as np
import pytest
import taichi as ti

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.kernels.state import FAR, FREE
from space_ti.maps import FloorPlan, procedural_map
from space_ti.methods import REGISTRY
from space_ti.methods.bases import FIELDS
from space_ti.methods.lane import Lane
from space_ti.reference import frontier_distance
from space_ti.scenes import Scene
from space_ti.simulation import Simulation

ROBOTS = 16
# The random walk covers by diffusion: more time than the field methods need, and a persistence whose
# correlation length (v dt / (1 - rho) = 2 m) is comparable to a room, so the run stays a few seconds.
COVER = SimConfig(max_time=1500.0, walk_persistence=0.99)


def small_building() -> FloorPlan:
    return procedural_map(seed=1, width=12, height=9, rooms=4)


def run_metrics(method: str, config: SimConfig = COVER, seed: int = 3) -> dict:
    sim = Simulation(Scene(small_building(), method, ROBOTS), config, seed=seed)
    sim.run(500)
    m = sim.metrics()
    sim.close()
    return m


# ------------------------------------------------------------------------------------------- every method
@pytest.mark.parametrize("method", ["frontier", "mmpf", "space", "alloc", "lane", "random"])
def test_method_covers_deterministically(method):
    first = run_metrics(method)
    assert first["t_cov"] is not None and first["coverage"] >= 0.95, f"{method} stalled at {first['coverage']:.3f}"
    again = run_metrics(method)  # the pooled state again: any stale method state would show here
    assert again == first


def test_registry_lists_every_method():
    assert set(REGISTRY) == {"frontier", "mmpf", "space", "alloc", "lane", "random"}
    for name, cls in REGISTRY.items():
        assert cls.name == name and cls.description
        for key in cls.parameters:
            assert hasattr(SimConfig(), key), f"{name} names an unknown parameter {key}"


# ------------------------------------------------------------------------------------------- random
def guidance_headings(config: SimConfig, ticks: int, corrupt_field: bool = False) -> np.ndarray:
    """(ticks, N) angle of each robot's guidance vector, tick by tick."""
    sim = Simulation(Scene(small_building(), "random", ROBOTS), config, seed=5)
    out = []
    rng = np.random.default_rng(0)
    for _ in range(ticks):
        if corrupt_field:
            dist = sim.state.dist
            dist.from_numpy(rng.integers(0, 50, dist.shape, dtype=np.int32))
        sim.step(1)
        g = sim.state.guide.to_numpy()[0, :ROBOTS]
        np.testing.assert_allclose(np.hypot(g[:, 0], g[:, 1]), 1.0, atol=1e-5)
        out.append(np.arctan2(g[:, 1], g[:, 0]))
    sim.close()
    return np.array(out)


@pytest.mark.parametrize("rho", [0.99, 0.6])
def test_random_turning_angle_follows_wrapped_cauchy(rho):
    h = guidance_headings(COVER.replace(walk_persistence=rho), 300)
    turn = np.angle(np.exp(1j * np.diff(h, axis=0)))
    # E[cos] = rho; the standard error of the mean over 4800 turns is below 0.01 for these rho.
    assert abs(np.cos(turn).mean() - rho) < 0.03
    # Symmetric turns: no handedness in the walk.
    assert abs(np.sin(turn).mean()) < 0.03
    # Heavy tails set the wrapped Cauchy apart from a wrapped normal of the same E[cos]: its median
    # |turn| is 2 atan((1 - rho) / (1 + rho)), far below a normal's.
    expected = 2 * np.arctan((1 - rho) / (1 + rho))
    assert np.median(np.abs(turn)) == pytest.approx(expected, rel=0.15)


def test_random_ignores_the_frontier_field():
    plain = guidance_headings(COVER, 40)
    scrambled = guidance_headings(COVER, 40, corrupt_field=True)
    np.testing.assert_array_equal(plain, scrambled)


# ------------------------------------------------------------------------------------------- lane
def test_lane_on_frontier_is_frontier_plus_the_tangential_term():
    cfg = SimConfig(w_f=0.7, w_t=0.3, lane_base="frontier")
    lane = REGISTRY["lane"](None).weights(cfg)
    assert lane == {"w_f": 0.7, "w_e": 0.0, "w_rho": 0.0, "w_t": 0.3}
    assert REGISTRY["frontier"](None).weights(cfg)["w_t"] == 0.0
    # With the tangential term off, lane is the frontier planner, bit for bit.
    assert run_metrics("lane+frontier", COVER.replace(w_t=0.0)) == run_metrics("frontier")


@pytest.mark.parametrize("reading, terms", [("frontier", ("w_f",)), ("density", ("w_f", "w_rho")),
                                            ("space", ("w_f", "w_e", "w_rho"))])
def test_a_reading_keeps_its_field_terms_beside_the_method(reading, terms):
    cfg = SimConfig(w_f=0.7, w_e=0.3, w_rho=0.2, w_t=0.4)
    full = {"w_f": 0.7, "w_e": 0.3, "w_rho": 0.2}
    kept = {k: (v if k in terms else 0.0) for k, v in full.items()}
    assert REGISTRY["lane"](None).weights(cfg.replace(lane_base=reading)) == {**kept, "w_t": 0.4}
    alloc = REGISTRY["alloc"].__new__(REGISTRY["alloc"])  # weights need no fields
    assert alloc.weights(cfg.replace(alloc_base=reading)) == {**kept, "w_t": 0.0}


@pytest.mark.parametrize("method, kept", [("frontier", ("D_f",)), ("mmpf", ("D_f", "rho")), ("space", FIELDS),
                                          ("alloc", ("D_f", "rho")), ("alloc+frontier", ("D_f",)), ("lane", FIELDS),
                                          ("lane+density", ("D_f", "rho")), ("random", ())])
def test_the_tick_maintains_only_the_shared_fields_the_method_reads(method, kept):
    sim = Simulation(Scene(small_building(), method, ROBOTS), COVER, seed=3, stop_at_target=False)
    assert sim.keeps == kept
    sim.step(200)
    assert sim.explore_field().any() == ("phi_e" in kept)
    assert sim.density_field().any() == ("rho" in kept)
    W = small_building().occ.shape[1]
    stored = sim._grid(sim.state.dist, 0)
    assert (stored < FAR).any() == ("D_f" in kept)  # the random walk's D_f is still the cleared one
    # Asked for, D_f is the BFS of the known map: at the last update if kept, now if not.
    if "D_f" not in kept:
        want = frontier_distance(sim.known_map().reshape(-1), sim.layout.cspace.reshape(-1).astype(np.uint8), W)
        assert (sim.frontier_distance().reshape(-1) == np.where(want >= FAR, -1, want)).all()
    sim.close()


def test_a_variant_is_its_method_with_the_reading_set():
    sim = Simulation(Scene(small_building(), "lane+space", ROBOTS), COVER.replace(w_t=0.0), seed=3)
    assert sim.config.lane_base == "space" and isinstance(sim.method, Lane)
    sim.close()
    # Without its own term, each reading of lane and alloc is the field method with the same terms.
    assert run_metrics("lane+space", COVER.replace(w_t=0.0)) == run_metrics("space")
    assert run_metrics("alloc+density", COVER.replace(alloc_clusters=1)) == run_metrics("mmpf")
    with pytest.raises(SpaceError, match="sets lane_base = space, but the configuration says density"):
        Simulation(Scene(small_building(), "lane+space", ROBOTS), COVER.replace(lane_base="density"))


@ti.data_oriented
class HeadOnLane(Lane):
    """Lane's weights with a fixed guidance: robot 0 wants +x, robot 1 wants -x."""

    name = "test-head-on-lane"

    @ti.func
    def guidance(self, st: ti.template(), b: ti.i32, i: ti.i32, t: ti.i32) -> ti.math.vec2:
        return ti.math.vec2(1.0 - 2.0 * ti.cast(i % 2, ti.f32), 0.0)


def corridor() -> FloorPlan:
    occ = np.ones((20, 100), np.uint8)
    occ[5:15, 5:95] = 0  # 9 m x 1 m, centre line y = 1 m
    return FloorPlan("corridor", occ, 0.1, "test", 0, "corridor")


def crossing(monkeypatch, w_t: float, offset: float) -> np.ndarray:
    """Two robots start 4 m apart facing each other, robot 0 `offset` m left of robot 1 (seen from
    robot 0); returns their y when they pass each other."""
    monkeypatch.setitem(REGISTRY, HeadOnLane.name, HeadOnLane)
    sim = Simulation(Scene(corridor(), HeadOnLane.name, 2), SimConfig(w_t=w_t, max_time=40.0), seed=1,
                     stop_at_target=False)
    sim.set_poses(np.array([[3.0, 1.0 + offset / 2], [7.0, 1.0 - offset / 2]]), np.array([0.0, np.pi]))
    for _ in range(300):
        sim.step(1)
        p = sim.positions()
        if p[0, 0] > p[1, 0]:
            sim.close()
            return p[:, 1] - 1.0
    sim.close()
    pytest.fail("the robots never passed each other")


def test_lane_passes_right_to_right(monkeypatch):
    # Robot 0 drives +x, so its right is -y; robot 1 drives -x, its right is +y. An offset that would
    # have them pass left-to-left does not change the side.
    for offset in (0.04, -0.04):
        y0, y1 = crossing(monkeypatch, 1.0, offset)
        assert y0 < -0.1 and y1 > 0.1, f"offset {offset}: passed at y = {y0:.3f}, {y1:.3f}"


def hall() -> FloorPlan:
    occ = np.ones((20, 160), np.uint8)
    occ[5:15, 5:155] = 0  # 15 m x 1 m, y in [0.5, 1.5]
    return FloorPlan("hall", occ, 0.1, "test", 0, "hall")


def head_on_contacts(monkeypatch, w_t: float, per_stream: int = 12, ticks: int = 700) -> tuple[int, int]:
    """Two streams of `per_stream` robots, two abreast, start at the ends of a 15 m x 1 m hall with guidance
    toward the opposite end. Returns (head-on, all) contact pair-ticks, classified as the contact anatomy
    classifies them: a contact pair is jammed when both speeds are below 0.25 x wheel_speed, and head-on
    when not jammed and cos(theta_i - theta_j) < -cos(45 deg)."""
    monkeypatch.setitem(REGISTRY, HeadOnLane.name, HeadOnLane)
    cfg = SimConfig(w_t=w_t, max_time=100.0)
    n = 2 * per_stream
    sim = Simulation(Scene(hall(), HeadOnLane.name, n), cfg, seed=1, stop_at_target=False)
    pos, theta = np.zeros((n, 2)), np.zeros(n)
    for k in range(per_stream):  # HeadOnLane drives even robots +x, odd ones -x
        pos[2 * k] = (1.0 + 0.45 * (k // 2), 0.8 + 0.4 * (k % 2))
        pos[2 * k + 1] = (14.0 - 0.45 * (k // 2), 0.8 + 0.4 * (k % 2))
        theta[2 * k + 1] = np.pi
    sim.set_poses(pos, theta)
    reach = 2 * cfg.robot_radius + cfg.contact_clearance
    i, j = np.triu_indices(n, 1)
    head_on = contacts = 0
    for _ in range(ticks):
        sim.step(1)
        p, h = sim.positions(), sim.headings()
        speed = np.hypot(*sim.state.vel.to_numpy()[0, :n].T)
        touching = np.hypot(*(p[i] - p[j]).T) < reach
        jammed = (speed[i] < 0.25 * cfg.wheel_speed) & (speed[j] < 0.25 * cfg.wheel_speed)
        head_on += int((touching & ~jammed & (np.cos(h[i] - h[j]) < -np.cos(np.pi / 4))).sum())
        contacts += int(touching.sum())
    sim.close()
    return head_on, contacts


def test_lanes_cut_head_on_contacts_of_opposing_streams(monkeypatch):
    off, _ = head_on_contacts(monkeypatch, 0.0)
    on, _ = head_on_contacts(monkeypatch, 1.0)
    assert off >= 20, f"the staged streams should meet head-on without lanes, got {off} pair-ticks"
    assert 3 * on <= off, f"lanes on: {on} head-on pair-ticks, off: {off}"


def test_lane_without_tangential_term_has_no_hand(monkeypatch):
    # w_t = 0: the side follows the start offset, and the mirrored start passes mirrored.
    left = crossing(monkeypatch, 0.0, 0.04)
    right = crossing(monkeypatch, 0.0, -0.04)
    assert left[0] > 0.1 and left[1] < -0.1  # each passed on its own left
    np.testing.assert_allclose(left, -right, atol=1e-3)


# ------------------------------------------------------------------------------------------- alloc
def fork() -> FloorPlan:
    """A corridor, 1 m wide, y in [1, 2], x in [2, 13], with a wider chamber at x in [3.3, 4.9] (where the
    swarm starts) and an arm turning up at the left end. With a 4 m sensing radius the arm's frontier,
    just round the corner, is about 2 m from the robots and the corridor's is about 4 m down the right."""
    occ = np.ones((50, 140), np.uint8)
    occ[10:20, 20:130] = 0
    occ[6:24, 33:49] = 0
    occ[10:45, 20:30] = 0
    return FloorPlan("fork", occ, 0.1, "test", 0, "fork")


FORK = SimConfig(sensing_radius=4.0, max_time=60.0)


def fork_run(clusters: int):
    """Each robot's x displacement after 6 s under alloc on bare D_f, its assignment at tick 0 and at the end, the
    clusters' distance fields and the start positions."""
    sim = Simulation(Scene(fork(), "alloc+frontier", 2), FORK.replace(alloc_clusters=clusters), seed=1)
    start = sim.positions().copy()
    first = sim.method.assignment().copy()
    dist = sim.method.cluster_distance()
    sim.step(60)
    dx = sim.positions()[:, 0] - start[:, 0]
    last = sim.method.assignment().copy()
    sim.close()
    return dx, first, last, dist, start


def test_alloc_on_frontier_with_one_cluster_is_the_frontier_planner():
    # One kept cluster absorbs every other, so its field is D_f: the same run, bit for bit.
    assert run_metrics("alloc+frontier", COVER.replace(alloc_clusters=1)) == run_metrics("frontier")


def test_alloc_splits_robots_that_frontier_sends_together():
    dx, first, *_ = fork_run(1)  # the frontier planner (previous test)
    assert (first == 0).all()
    assert (dx < -0.3).all(), f"frontier should send both robots to the near arm, moved {dx}"

    dx, first, last, dist, start = fork_run(8)
    assert sorted(first) == [0, 1], f"two clusters, one robot each, got {first}"
    assert (last == first).all()
    assert sorted(np.sign(dx)) == [-1, 1] and (np.abs(dx) > 0.3).all(), f"moved {dx}"
    # The robot sent right is the one nearer the right cluster, which is the far one for both robots:
    # the rank rule, not an arbitrary split.
    cells = (start[:, 1] / 0.1).astype(int) * fork().occ.shape[1] + (start[:, 0] / 0.1).astype(int)
    r = int(np.argmax(dx))
    far, near = first[r], first[1 - r]
    assert dist[far, cells[r]] < dist[far, cells[1 - r]]
    assert dist[far, cells[r]] > dist[near, cells[r]] and dist[far, cells[1 - r]] > dist[near, cells[1 - r]]


def minpos_reference(known: np.ndarray, walkable: np.ndarray, dist_f: np.ndarray, kmax: int) -> list[np.ndarray]:
    """The kept clusters' distance fields (FAR where unreachable) by the definition in space_ti/methods/alloc.py,
    from scratch: components of the frontier cells, the kmax largest kept (ties: the first in row-major order),
    every frontier cell labelled by the kept cluster whose label wave reaches it first, and a BFS from each."""
    H, W = known.shape
    frontier = (dist_f == 0).reshape(-1)
    n, comp = cv2.connectedComponents((dist_f == 0).astype(np.uint8), connectivity=8)
    comp = comp.reshape(-1)
    first = {int(comp[c]): c for c in np.nonzero(frontier)[0][::-1]}
    sizes = np.bincount(comp[frontier], minlength=n)
    kept = sorted(first, key=lambda lab: (-sizes[lab], first[lab]))[:kmax]
    label = np.full(H * W, -1)
    queue = collections.deque()
    for c in np.nonzero(frontier)[0]:
        if comp[c] in kept:
            label[c] = kept.index(comp[c])
            queue.append(c)
    walk = walkable.reshape(-1)
    while queue:
        c = queue.popleft()
        for n_ in (c - 1, c + 1, c - W, c + W):  # the wavefront's neighbour order (kernels/state.py)
            if label[n_] == -1 and walk[n_]:
                label[n_] = label[c]
                queue.append(n_)
    fields = []
    for k in range(len(kept)):
        d = np.full(H * W, FAR)
        wave, level = np.nonzero(frontier & (label == k))[0], 0
        d[wave] = 0
        while wave.size:
            level += 1
            nb = np.unique((wave[:, None] + np.array([-1, 1, -W, W])).reshape(-1))
            wave = nb[walk[nb] & (d[nb] == FAR)]
            d[wave] = level
        fields.append(d)
    return fields


@pytest.mark.parametrize("clusters", [2, 8])
def test_alloc_cluster_fields_are_minpos_from_scratch_at_every_update(clusters):
    # Two kept clusters merge most frontier components into them; eight keep most of them apart.
    config = COVER.replace(alloc_clusters=clusters)
    sim = Simulation(Scene(small_building(), "alloc", ROBOTS), config, seed=2, stop_at_target=False)
    walkable = (sim.layout.cspace == 1)
    period = config.field_period_ticks
    checked = merged = 0
    while sim.tick_of() < 40 * period:
        sim.step(period)
        known = sim.known_map()
        want = minpos_reference(known, walkable & (known == FREE), sim.frontier_distance(), clusters)
        got = sim.method.cluster_distance()
        assert len(got) == len(want), f"tick {sim.tick_of()}: {len(got)} clusters kept, {len(want)} by definition"
        for k, d in enumerate(want):
            np.testing.assert_array_equal(got[k], np.where(d >= FAR, -1, d),
                                          err_msg=f"cluster {k}, tick {sim.tick_of()}")
        checked += len(want)
        merged += int(cv2.connectedComponents((sim.frontier_distance() == 0).astype(np.uint8), connectivity=8)[0]
                      - 1 > len(want))
    sim.close()
    assert checked > 40 and (merged > 0) == (clusters == 2), (checked, merged)


def two_rooms() -> FloorPlan:
    """A corridor, y in [1, 2], x in [1, 15], with a room up an arm at each end and a wider chamber at x in
    [4, 6] where the swarm starts: nearer the left room (about 4 m) than the right one (about 10 m). The
    10 m sensing radius shows the whole corridor at once, so the rooms' doorways are the two frontiers."""
    occ = np.ones((60, 170), np.uint8)
    occ[10:20, 10:150] = 0
    occ[4:26, 40:60] = 0
    occ[10:55, 10:20] = 0
    occ[10:55, 140:150] = 0
    return FloorPlan("two-rooms", occ, 0.1, "test", 0, "two-rooms")


def two_rooms_dx(method: str, clusters: int) -> np.ndarray:
    """Each of 8 robots' x displacement after 15 s."""
    cfg = SimConfig(sensing_radius=10.0, max_time=60.0, alloc_clusters=clusters)
    sim = Simulation(Scene(two_rooms(), method, 8), cfg, seed=1)
    start = sim.positions()[:, 0].copy()
    sim.step(150)
    dx = sim.positions()[:, 0] - start
    sim.close()
    return dx


@pytest.mark.parametrize("method", ["alloc+frontier", "alloc+density"])
def test_alloc_splits_a_swarm_between_two_frontiers(method):
    near = two_rooms_dx(method, 1)  # one cluster: the frontier planner
    assert (near < -0.5).all(), f"frontier should send the whole swarm to the nearer room, moved {near}"
    split = two_rooms_dx(method, 8)
    assert (split > 1.0).sum() >= 3 and (split < -1.0).sum() >= 3, f"moved {split}"


def test_alloc_refuses_cluster_fields_beyond_memory(monkeypatch):
    """The method's own fields count against the budget before anything is allocated: a budget that holds
    the shared fields and half of alloc's is refused, naming alloc's share."""
    from space_ti import capacity
    from space_ti.kernels.state import sensing_disk
    from space_ti.methods.alloc import Alloc

    plan = fork()
    _, robots, cells = capacity.state_key(1, 3, plan.occ.shape, FORK, "alloc")[:3]
    core = capacity.field_bytes(1, robots, cells, sensing_disk(FORK.sensing_radius / 0.1).shape[0], FORK.max_ticks, 0)
    monkeypatch.setattr(capacity, "memory_limit", lambda: core + Alloc.field_bytes(1, robots, cells) // 2)
    with pytest.raises(SpaceError, match=r"GiB of fields \(.* GiB of them alloc's own\)"):
        Simulation(Scene(plan, "alloc", 3), FORK, seed=1)
    Simulation(Scene(plan, "frontier", 3), FORK, seed=1).close()  # the shared fields alone fit


def test_alloc_cluster_cap_is_a_whole_number_in_range():
    with pytest.raises(SpaceError, match="whole number"):
        SimConfig(alloc_clusters=2.5)
    with pytest.raises(SpaceError, match="outside"):
        SimConfig(alloc_clusters=17)
