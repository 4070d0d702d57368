"""Wavefronts over the known map: the frontier-distance field D_f, the multi-source BFS distance from all
frontier cells over known traversable cells, kept up to date from the cells revealed since its last update;
and the wavefront it is made of, which methods reuse for their own fields."""

import taichi as ti

from space_ti.kernels.state import D_H, D_W, FAR, FREE, NEIGHBOURS4, UNKNOWN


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
def wavefront(st: ti.template(), b: ti.i32, queue: ti.template(), tail: ti.i32, grid: ti.template(), row: ti.i32,
              expand: ti.template()):
    """Breadth first from the `tail` cells queued in queue[b, :]: each cell c taken from the queue offers
    its four neighbours n to expand(st, b, grid, row, grid[row, c], n), which writes grid[row, n] and
    returns 1 if n joins the wave.

    A serial FIFO queue: on the CPU one pass over the queue beats a launch per wavefront level, and the
    environments of a batch run in parallel. Free cells are never on the map border, so c±1, c±W exist.
    """
    W = st.dims[D_W]
    head = 0
    while head < tail:
        c = queue[b, head]
        head += 1
        v = grid[row, c]
        for k in ti.static(range(4)):
            n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            if expand(st, b, grid, row, v, n) == 1:
                queue[b, tail] = n
                tail += 1


@ti.func
def nearer(st: ti.template(), b: ti.i32, grid: ti.template(), row: ti.i32, v: ti.i32, n: ti.i32) -> ti.i32:
    """A distance wave: a traversable cell farther than v + 1 takes that distance."""
    joined = 0
    if grid[row, n] > v + 1 and traversable(st, b, n) == 1:
        grid[row, n] = v + 1
        joined = 1
    return joined


@ti.func
def frontier_bfs(st: ti.template(), b: ti.i32, grid: ti.template(), queue: ti.template()):
    """D_f of environment b's known map from scratch into grid[b, :]: the definition that
    `update_frontier_distance` keeps, and the check of it."""
    tail = 0
    for c in range(st.dims[D_W] * st.dims[D_H]):
        d = FAR
        if is_frontier(st, b, c) == 1:
            d = 0
            queue[b, tail] = c
            tail += 1
        grid[b, c] = d
    wavefront(st, b, queue, tail, grid, b, nearer)


# The incremental update: the map only gains known cells, so the graph of traversable cells only gains cells
# and the frontier changes in two ways: revealed traversable cells with an unknown neighbour join it, and
# frontier cells whose last unknown neighbour was revealed leave it (no other cell can become frontier).
# Leaving raises distances, joining lowers them. The raise wave marks every cell whose distance no longer
# has a supporting neighbour one step nearer a frontier by storing -(d + 1) in place of its old distance d,
# level by level; the marked and the new cells then take the best distance their unmarked neighbours
# offer, and a lower wave spreads from them in increasing distance. Integer distances make the result the
# full BFS exactly, at a cost in the cells that changed, not the map.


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
def raise_wave(st: ti.template(), b: ti.i32) -> ti.i32:
    """Mark the frontier cells that stopped being frontier, then every cell whose distance depended on them
    alone; returns how many, listed in queue[b, :].

    The queue holds marked cells in increasing old distance, so when a cell at distance d is taken every
    cell at distance d that will be marked is marked, and its neighbours at d + 1 can be judged."""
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
        for k in ti.static(range(4)):
            n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            if st.dist[b, n] == d + 1 and unsupported(st, b, n, d) == 1:
                st.dist[b, n] = -(d + 1) - 1
                st.queue[b, tail] = n
                tail += 1
    return tail


@ti.func
def offered_distance(st: ti.template(), b: ti.i32, c: ti.i32) -> ti.i32:
    """0 for a frontier cell, else one more than its nearest unmarked neighbour (FAR: none reached)."""
    W = st.dims[D_W]
    v = FAR
    if is_frontier(st, b, c) == 1:
        v = 0
    else:
        for k in ti.static(range(4)):
            d = st.dist[b, c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W]
            if d >= 0 and d < FAR:
                v = ti.min(v, d + 1)
    return v


@ti.func
def sift_down(st: ti.template(), b: ti.i32, root: ti.i32, size: ti.i32):
    """Restore the max-heap by D_f of queue[b, :size] below `root`."""
    r = root
    going = 1
    while going == 1:
        child = 2 * r + 1
        going = 0
        if child < size:
            if child + 1 < size:
                if st.dist[b, st.queue[b, child + 1]] > st.dist[b, st.queue[b, child]]:
                    child += 1
            if st.dist[b, st.queue[b, child]] > st.dist[b, st.queue[b, r]]:
                top = st.queue[b, r]
                st.queue[b, r] = st.queue[b, child]
                st.queue[b, child] = top
                r = child
                going = 1


@ti.func
def sort_by_distance(st: ti.template(), b: ti.i32, size: ti.i32):
    """Heapsort queue[b, :size] by D_f, nearest first (in place: the queue is the only spare grid)."""
    i = size // 2 - 1
    while i >= 0:
        sift_down(st, b, i, size)
        i -= 1
    end = size - 1
    while end > 0:
        top = st.queue[b, 0]
        st.queue[b, 0] = st.queue[b, end]
        st.queue[b, end] = top
        sift_down(st, b, 0, end)
        end -= 1


@ti.func
def lower_wave(st: ti.template(), b: ti.i32, seeds: ti.i32):
    """Spread distances from the `seeds` cells of queue[b, :] (sorted, nearest first), merged with the
    wave's own FIFO (in `revealed`, consumed by now) so cells are taken in increasing distance: each cell
    joins the FIFO at most once.

    A seed the wave has lowered meanwhile is also in the FIFO; taken again, it lowers nothing."""
    W = st.dims[D_W]
    s, head, tail = 0, 0, 0
    while s < seeds or head < tail:
        # Nested tests: Taichi's `and` and `or` evaluate both sides, and an index past the end is unsafe.
        seed = 0
        if head == tail:
            seed = 1
        elif s < seeds:
            if st.dist[b, st.queue[b, s]] <= st.dist[b, st.revealed[b, head]]:
                seed = 1
        c = 0
        if seed == 1:
            c = st.queue[b, s]
            s += 1
        else:
            c = st.revealed[b, head]
            head += 1
        v = st.dist[b, c]
        for k in ti.static(range(4)):
            n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
            if nearer(st, b, st.dist, b, v, n) == 1:
                st.revealed[b, tail] = n
                tail += 1


@ti.func
def update_frontier_distance(st: ti.template(), b: ti.i32):
    """D_f of the known map from D_f of the map as it was `revealed_n` revealed cells ago (all FAR after
    `clear`, when every known cell is revealed), equal to `frontier_bfs`."""
    marked = raise_wave(st, b)
    pending = marked
    for j in range(st.revealed_n[b]):
        r = st.revealed[b, j]
        if traversable(st, b, r) == 1:
            st.queue[b, pending] = r
            pending += 1
    seeds = 0
    for j in range(pending):
        c = st.queue[b, j]
        v = offered_distance(st, b, c)
        st.dist[b, c] = v
        if v < FAR:
            st.queue[b, seeds] = c
            seeds += 1
    sort_by_distance(st, b, seeds)
    lower_wave(st, b, seeds)
    st.revealed_n[b] = 0
