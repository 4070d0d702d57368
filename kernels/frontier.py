"""Wavefronts over the known map: the frontier-distance field D_f, a multi-source BFS from all frontier
cells, and the wavefront it is made of, which methods reuse for their own fields."""

import taichi as ti

from space_ti.kernels.state import D_H, D_W, FAR, FREE, NEIGHBOURS4, UNKNOWN


@ti.func
def traversable(st: ti.template(), b: ti.i32, c: ti.i32) -> ti.i32:
    return ti.cast(st.known[b, c] == FREE and st.cspace[c] == 1, ti.i32)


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
def frontier_bfs(st: ti.template(), b: ti.i32):
    """D_f over known traversable cells; a frontier cell is one with an unknown 4-neighbour."""
    W = st.dims[D_W]
    tail = 0
    for c in range(st.dims[D_W] * st.dims[D_H]):
        d = FAR
        if traversable(st, b, c) == 1:
            unknown = 0
            for k in ti.static(range(4)):
                if st.known[b, c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W] == UNKNOWN:
                    unknown = 1
            if unknown == 1:
                d = 0
                st.queue[b, tail] = c
                tail += 1
        st.dist[b, c] = d
    wavefront(st, b, st.queue, tail, st.dist, b, nearer)
