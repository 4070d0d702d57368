"""Spatial hash for neighbour queries: robots counting-sorted by bucket, in robot order within a bucket.

Buckets are square, `consts[C.bucket]` metres on a side, with row-major ids over the map. The table tiles
the map: slot (bx mod cols, by mod rows) of a cols x rows tile 2 to 9 times the swarm's side when packed
(`hash_slots`), so buckets share a slot only if a tile apart, and never within a crowd, whose queries
therefore read few entries of other buckets (docs/performance.md compares a multiplicative hash). A query
reads each row of its span as runs of consecutive slots and checks each entry's bucket id, so sharing a
slot never duplicates or invents a neighbour; entries come in bucket order, robot order within a bucket,
whatever the table and its size.
Building is O(N + table) per environment and serial, hence deterministic.
"""

import taichi as ti

from space_ti.kernels.state import C, D_BUCKET_COLS, D_HASH, D_HASH_COLS, D_ROBOTS


@ti.func
def bucket_xy(st: ti.template(), p):
    inv = 1.0 / st.consts[C.bucket]
    return ti.max(ti.cast(ti.floor(p.x * inv), ti.i32), 0), ti.max(ti.cast(ti.floor(p.y * inv), ti.i32), 0)


@ti.func
def slot_of(st: ti.template(), bx: ti.i32, by: ti.i32) -> ti.i32:
    """The slot of bucket (bx, by): its place in the table's tile, repeated over the map."""
    cols = st.dims[D_HASH_COLS]
    return (bx & (cols - 1)) | ((by * cols) & (st.dims[D_HASH] - 1))


@ti.func
def build_hash(st: ti.template(), b: ti.i32):
    for s in range(st.dims[D_HASH]):
        st.hash_fill[b, s] = 0
    for i in range(st.dims[D_ROBOTS]):
        bx, by = bucket_xy(st, st.pos[b, i])
        bucket = by * st.dims[D_BUCKET_COLS] + bx
        st.bucket_of[b, i] = bucket
        s = slot_of(st, bx, by)
        st.hash_fill[b, s] = st.hash_fill[b, s] + 1
    total = 0
    for s in range(st.dims[D_HASH]):
        st.hash_start[b, s] = total
        total += st.hash_fill[b, s]
        st.hash_fill[b, s] = 0
    st.hash_start[b, st.dims[D_HASH]] = total
    for i in range(st.dims[D_ROBOTS]):
        bucket = st.bucket_of[b, i]
        by = bucket // st.dims[D_BUCKET_COLS]
        s = slot_of(st, bucket - by * st.dims[D_BUCKET_COLS], by)
        st.hash_ids[b, st.hash_start[b, s] + st.hash_fill[b, s]] = i
        st.hash_fill[b, s] = st.hash_fill[b, s] + 1


@ti.func
def query_span(st: ti.template(), p, radius: ti.f32):
    """Bucket rectangle (x0, x1, y0, y1), inclusive, that holds every robot within `radius` of p."""
    bx, by = bucket_xy(st, p)
    reach = ti.cast(ti.ceil(radius / st.consts[C.bucket]), ti.i32)
    return ti.max(bx - reach, 0), ti.min(bx + reach, st.dims[D_BUCKET_COLS] - 1), ti.max(by - reach, 0), by + reach


@ti.func
def row_run(st: ti.template(), b: ti.i32, by: ti.i32, x0: ti.i32, x1: ti.i32):
    """The hash entries of buckets x0 .. last of row `by`, for the longest run of them (last <= x1) whose
    slots are consecutive, so one loop reads them: (last + 1, first entry, end entry, first bucket id,
    last bucket id). An entry is the run's iff its bucket id lies in first .. last id; a query calls
    again from last + 1 while that is within its span."""
    last = ti.min(x1, x0 | (st.dims[D_HASH_COLS] - 1))
    row = by * st.dims[D_BUCKET_COLS]
    return (last + 1, st.hash_start[b, slot_of(st, x0, by)], st.hash_start[b, slot_of(st, last, by) + 1],
            row + x0, row + last)



@ti.func
def for_each_neighbour(st: ti.template(), b: ti.i32, i: ti.i32, p, radius: ti.f32, visit: ti.template(),
                       acc: ti.template()):
    """visit(st, b, i, j, acc) for every robot j != i whose bucket lies in the span of `radius` around p, in
    bucket order and robot order within a bucket; `acc` (passed by reference) carries what the visitor
    needs and sums."""
    x0, x1, y0, y1 = query_span(st, p, radius)
    for by in range(y0, y1 + 1):
        xa = x0
        while xa <= x1:
            xa, q0, q1, lo, hi = row_run(st, b, by, xa, x1)
            for q in range(q0, q1):
                j = st.hash_ids[b, q]
                if j != i and lo <= st.bucket_of[b, j] <= hi:
                    visit(st, b, i, j, acc)
