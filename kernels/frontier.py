"""Wavefronts over the known map: the frontier-distance field D_f, the multi-source BFS distance from all
frontier cells over known traversable cells, kept up to date from the cells revealed since its last update;
and the wavefront it is made of, which methods reuse for their own fields.

D_f is FAR at a traversable cell no frontier reaches and OFF_GRAPH_FAR at every other cell, so a wave
tells the cells it may enter by their distance."""

import taichi as ti

from space_ti.kernels.state import D_H, D_W, FAR, FREE, NEIGHBOURS4, OFF_GRAPH_FAR, RADIX_BITS, UNKNOWN


@ti.func
def traversable(st: ti.template(), b: ti.i32, c: ti.i32) -> ti.i32:
    return ti.cast(st.known[b, c] == FREE and st.cspace[c] == 1, ti.i32)


@ti.func
def is_frontier(st: ti.template(), b: ti.i32, c: ti.i32) -> ti.i32:
    """A frontier cell is a traversable cell with an unknown 4-neighbour."""
    W = st.dims[D_W]
    unknown = 0
    if traversable(st, b, c) == 1:
        for k in ti.static(range(4)):
            if st.known[b, c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W] == UNKNOWN:
                unknown = 1
    return unknown


@ti.func
def flood(st: ti.template(), b: ti.i32, queue: ti.template(), tail: ti.i32, grid: ti.template(), row: ti.i32,
          open_value: ti.i32, step: ti.template()):
    """A wavefront whose cells join at their first offer: breadth first from the `tail` cells queued in
    queue[b, :], each cell c taken from the queue gives every neighbour still holding `open_value` the value
    grid[row, c] + step. The caller marks with `open_value` the cells the wave may reach, and no others, so a
    neighbour is judged by one read.

    A serial FIFO queue: on the CPU one pass over the queue beats a launch per wavefront level, and the
    environments of a batch run in parallel. Traversable cells are never on the map border, so c±1, c±W
    exist."""
    W = st.dims[D_W]
    head = 0
    while head < tail:
        c = queue[b, head]
        head += 1
        v = grid[row, c] + step
        for k in ti.static(range(4)):
            n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            if grid[row, n] == open_value:
                grid[row, n] = v
                queue[b, tail] = n
                tail += 1


@ti.func
def nearer(st: ti.template(), b: ti.i32, n: ti.i32, v: ti.i32) -> ti.i32:
    """A distance wave through D_f: a traversable cell farther than v + 1 takes that distance."""
    joined = 0
    d = st.dist[b, n]
    if d > v + 1 and d <= FAR:
        st.dist[b, n] = v + 1
        joined = 1
    return joined


@ti.func
def frontier_bfs(st: ti.template(), b: ti.i32, grid: ti.template(), queue: ti.template()):
    """D_f of environment b's known map from scratch into grid[b, :]: the definition that
    `update_frontier_distance` keeps, and the check of it."""
    tail = 0
    for c in range(st.dims[D_W] * st.dims[D_H]):
        d = FAR if traversable(st, b, c) == 1 else OFF_GRAPH_FAR
        if is_frontier(st, b, c) == 1:
            d = 0
            queue[b, tail] = c
            tail += 1
        grid[b, c] = d
    flood(st, b, queue, tail, grid, b, FAR, 1)


# The incremental update: the map only gains known cells, so the graph of traversable cells only gains cells
# and the frontier changes in two ways: revealed traversable cells with an unknown neighbour join it, and
# frontier cells whose last unknown neighbour was revealed leave it (no other cell can become frontier).
# Leaving raises distances, joining lowers them. The raise wave marks every cell whose distance no longer
# has a supporting neighbour one step nearer a frontier, level by level; each marked and each new cell is
# offered one more than the nearest of its unmarked old neighbours, and a lower wave spreads from the
# offers in increasing distance. Integer distances make the result the full BFS exactly, at a cost in the
# cells that changed, not the map.
#
# While a cell is marked its D_f entry holds, in place of a distance, -(d + 1) for old distance d until the
# raise wave takes it, then -FAR - offer (a new cell holds that too): negative either way, so no other cell's
# judgement or offer reads it, until all offers are made.


@ti.func
def unsupported(st: ti.template(), b: ti.i32, n: ti.i32, d: ti.i32) -> ti.i32:
    """Whether cell n, at distance d + 1, has no unmarked neighbour at distance d."""
    W = st.dims[D_W]
    alone = 1
    for k in ti.static(range(4)):
        if st.dist[b, n + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W] == d:
            alone = 0
    return alone


@ti.func
def offered(v: ti.i32, d: ti.i32) -> ti.i32:
    """The offer v lowered by a neighbour at D_f entry d, if that is an unmarked old distance."""
    out = v
    if d >= 0 and d < FAR:
        out = ti.min(v, d + 1)
    return out


@ti.func
def raise_wave(st: ti.template(), b: ti.i32) -> ti.i32:
    """Mark the frontier cells that stopped being frontier, then every cell whose distance depended on them
    alone, each with its offer; returns how many, listed in queue[b, :].

    The queue holds marked cells in increasing old distance, so when a cell at distance d is taken every
    cell at distance d that will be marked is marked, its neighbours at d + 1 can be judged, and so all its
    neighbours are settled and it can be given its offer."""
    W = st.dims[D_W]
    cells = st.dims[D_W] * st.dims[D_H]
    tail = 0
    for j in range(st.revealed_n[b]):
        r = st.revealed[b, j]
        for k in ti.static(range(4)):
            # A revealed cell may lie on the map border: its neighbours there wrap or leave the grid.
            n = r + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            if n >= 0 and n < cells:
                if st.dist[b, n] == 0 and is_frontier(st, b, n) == 0:
                    st.dist[b, n] = -1
                    st.queue[b, tail] = n
                    tail += 1
    head = 0
    while head < tail:
        c = st.queue[b, head]
        head += 1
        d = -st.dist[b, c] - 1
        offer = FAR
        for k in ti.static(range(4)):
            n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            dn = st.dist[b, n]
            if dn == d + 1:
                if unsupported(st, b, n, d) == 1:
                    dn = -(d + 1) - 1
                    st.dist[b, n] = dn
                    st.queue[b, tail] = n
                    tail += 1
            offer = offered(offer, dn)
        st.dist[b, c] = -FAR - offer
    return tail


RADIX = 1 << RADIX_BITS


@ti.func
def radix_pass(st: ti.template(), b: ti.i32, src: ti.template(), dst: ti.template(), size: ti.i32, shift: ti.i32):
    """Stable counting sort of src[b, :size] into dst[b, :size] by digit `shift` of the cells' D_f."""
    for k in range(RADIX):
        st.radix_count[b, k] = 0
    for j in range(size):
        k = (st.dist[b, src[b, j]] >> shift) & (RADIX - 1)
        st.radix_count[b, k] += 1
    total = 0
    for k in range(RADIX):
        n = st.radix_count[b, k]
        st.radix_count[b, k] = total
        total += n
    for j in range(size):
        c = src[b, j]
        k = (st.dist[b, c] >> shift) & (RADIX - 1)
        dst[b, st.radix_count[b, k]] = c
        st.radix_count[b, k] += 1


@ti.func
def sort_by_distance(st: ti.template(), b: ti.i32, size: ti.i32, top: ti.i32):
    """Sort queue[b, :size], whose cells' D_f are at most `top`, nearest first: least significant digit
    first, through `revealed` (free until the lower wave). Distances are small integers, so a pass or two
    sort thousands of seeds in a few reads each, where a comparison sort reads each many times."""
    passes = 1  # the digits of `top`; a shift by 32 bits or more is undefined, so it is never made
    while passes * RADIX_BITS < 32:
        if (top >> (passes * RADIX_BITS)) == 0:
            break
        passes += 1
    for p in range(passes):
        if p % 2 == 0:
            radix_pass(st, b, st.queue, st.revealed, size, p * RADIX_BITS)
        else:
            radix_pass(st, b, st.revealed, st.queue, size, p * RADIX_BITS)
    if passes % 2 == 1:
        for j in range(size):
            st.queue[b, j] = st.revealed[b, j]


@ti.func
def lower_wave(st: ti.template(), b: ti.i32, seeds: ti.i32):
    """Spread distances from the `seeds` cells of queue[b, :] (sorted, nearest first), merged with the
    wave's own FIFO (in `revealed`, free by now) so cells are taken in increasing distance: each cell
    joins the FIFO at most once.

    A seed the wave lowered after it was sorted is in the FIFO too, and is skipped as a seed."""
    W = st.dims[D_W]
    s, head, tail = 0, 0, 0
    key = FAR  # the distance the next seed was sorted by
    if seeds > 0:
        key = st.dist[b, st.queue[b, 0]]
    while s < seeds or head < tail:
        c, v, seed = 0, 0, 0
        if head == tail:
            seed = 1
        else:
            c = st.revealed[b, head]
            v = st.dist[b, c]
            if s < seeds and key <= v:
                seed = 1
            else:
                head += 1
        stale = 0
        if seed == 1:
            c = st.queue[b, s]
            v = st.dist[b, c]
            stale = ti.cast(v < key, ti.i32)
            s += 1
            if s < seeds:
                key = st.dist[b, st.queue[b, s]]
        if stale == 0:
            for k in ti.static(range(4)):
                n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
                if nearer(st, b, n, v) == 1:
                    st.revealed[b, tail] = n
                    tail += 1


@ti.func
def update_frontier_distance(st: ti.template(), b: ti.i32):
    """D_f of the known map from D_f of the map as it was `revealed_n` revealed cells ago (all
    OFF_GRAPH_FAR after `clear`, when every known cell is revealed), equal to `frontier_bfs`."""
    W = st.dims[D_W]
    pending = raise_wave(st, b)
    for j in range(st.revealed_n[b]):
        r = st.revealed[b, j]
        if traversable(st, b, r) == 1:
            offer = 0
            if is_frontier(st, b, r) == 0:
                offer = FAR
                for k in ti.static(range(4)):
                    n = r + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
                    offer = offered(offer, st.dist[b, n])
            st.dist[b, r] = -FAR - offer
            st.queue[b, pending] = r
            pending += 1
    # The offers become distances and the finite ones, on the rim of the marked and new cells, the seeds.
    seeds, top = 0, 0
    for j in range(pending):
        c = st.queue[b, j]
        v = -(st.dist[b, c] + FAR)
        st.dist[b, c] = v
        if v < FAR:
            st.queue[b, seeds] = c
            seeds += 1
            top = ti.max(top, v)
    sort_by_distance(st, b, seeds, top)
    lower_wave(st, b, seeds)
    st.revealed_n[b] = 0
