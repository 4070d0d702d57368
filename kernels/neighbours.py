"""Spatial hash for neighbour queries: robots counting-sorted by bucket, in robot order within a bucket.

Buckets are square, `consts[C_BUCKET]` metres on a side; a bucket's id (row-major over the map) is hashed
into a power-of-two table, and a query checks each entry's bucket id so hash collisions never duplicate or
invent a neighbour. Building is O(N + table) per environment and serial, hence deterministic.
"""

import taichi as ti

from space_ti.kernels.state import C_BUCKET, D_BUCKET_COLS, D_HASH, D_ROBOTS

# Bucket edges and positions are rounded independently; a robot this close outside a bucket still counts.
NEAR_SLACK = 1e-4


@ti.func
def bucket_xy(st: ti.template(), p):
    inv = 1.0 / st.consts[C_BUCKET]
    return ti.max(ti.cast(ti.floor(p.x * inv), ti.i32), 0), ti.max(ti.cast(ti.floor(p.y * inv), ti.i32), 0)


@ti.func
def slot_of(st: ti.template(), bucket: ti.i32) -> ti.i32:
    return ti.cast((ti.cast(bucket, ti.u32) * ti.u32(2654435761)) >> 8, ti.i32) & (st.dims[D_HASH] - 1)


@ti.func
def build_hash(st: ti.template(), b: ti.i32):
    for s in range(st.dims[D_HASH]):
        st.hash_fill[b, s] = 0
    for i in range(st.dims[D_ROBOTS]):
        bx, by = bucket_xy(st, st.pos[b, i])
        bucket = by * st.dims[D_BUCKET_COLS] + bx
        st.bucket_of[b, i] = bucket
        s = slot_of(st, bucket)
        st.hash_fill[b, s] = st.hash_fill[b, s] + 1
    total = 0
    for s in range(st.dims[D_HASH]):
        st.hash_start[b, s] = total
        total += st.hash_fill[b, s]
        st.hash_fill[b, s] = 0
    st.hash_start[b, st.dims[D_HASH]] = total
    for i in range(st.dims[D_ROBOTS]):
        s = slot_of(st, st.bucket_of[b, i])
        st.hash_ids[b, st.hash_start[b, s] + st.hash_fill[b, s]] = i
        st.hash_fill[b, s] = st.hash_fill[b, s] + 1


@ti.func
def bucket_near(st: ti.template(), p, bx: ti.i32, by: ti.i32, radius: ti.f32) -> ti.i32:
    """Whether bucket (bx, by) of a query span may hold a robot within `radius` of p: the span is a
    rectangle, so its corner buckets often lie wholly beyond the disk and need not be scanned."""
    size = st.consts[C_BUCKET]
    gx = ti.max(bx * size - p.x, 0.0, p.x - (bx + 1) * size)
    gy = ti.max(by * size - p.y, 0.0, p.y - (by + 1) * size)
    reach = radius + NEAR_SLACK
    return ti.cast(gx * gx + gy * gy < reach * reach, ti.i32)


@ti.func
def query_span(st: ti.template(), p, radius: ti.f32):
    """Bucket rectangle (x0, x1, y0, y1), inclusive, that holds every robot within `radius` of p."""
    bx, by = bucket_xy(st, p)
    reach = ti.cast(ti.ceil(radius / st.consts[C_BUCKET]), ti.i32)
    return ti.max(bx - reach, 0), ti.min(bx + reach, st.dims[D_BUCKET_COLS] - 1), ti.max(by - reach, 0), by + reach
