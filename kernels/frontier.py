"""Frontier-distance field D_f: multi-source wavefront BFS from all frontier cells."""

import taichi as ti

from space_ti.kernels.state import D_H, D_W, FAR, FREE, UNKNOWN


@ti.func
def traversable(st: ti.template(), b: ti.i32, c: ti.i32) -> ti.i32:
    return ti.cast(st.known[b, c] == FREE and st.cspace[c] == 1, ti.i32)


@ti.func
def frontier_bfs(st: ti.template(), b: ti.i32):
    """D_f over known traversable cells; a frontier cell is one with an unknown 4-neighbour.

    A serial FIFO queue: on the CPU one pass over the queue beats a launch per wavefront level, and the
    environments of a batch run in parallel. Free cells are never on the map border, so c±1, c±W exist.
    """
    W = st.dims[D_W]
    tail = 0
    for c in range(st.dims[D_W] * st.dims[D_H]):
        d = FAR
        if traversable(st, b, c) == 1:
            if (st.known[b, c - 1] == UNKNOWN or st.known[b, c + 1] == UNKNOWN
                    or st.known[b, c - W] == UNKNOWN or st.known[b, c + W] == UNKNOWN):
                d = 0
                st.queue[b, tail] = c
                tail += 1
        st.dist[b, c] = d
    head = 0
    while head < tail:
        c = st.queue[b, head]
        head += 1
        nd = st.dist[b, c] + 1
        for k in ti.static(range(4)):
            n = c + ti.static((-1, 1, 0, 0)[k]) + ti.static((0, 0, -1, 1)[k]) * W
            if st.dist[b, n] > nd and traversable(st, b, n) == 1:
                st.dist[b, n] = nd
                st.queue[b, tail] = n
                tail += 1
