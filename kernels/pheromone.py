"""Explore pheromone phi_e and density rho with lazy evaporation.

A cell stores its value at the tick it was last touched; the value at tick t is that times gamma^(t - t0).
Deposits bring a cell up to date first, so after k ticks without deposits a value is exactly gamma^k times
what it was (eqs. 1-2, deposit then evaporate: phi_t = gamma (phi_{t-1} + d_t)), and no tick visits every cell.
"""

import taichi as ti

from space_ti.kernels.state import POW_TABLE


@ti.func
def decay(table: ti.template(), b: ti.i32, k: ti.i32, gamma: ti.f32) -> ti.f32:
    r = ti.f32(0.0)
    if k < POW_TABLE:
        r = table[b, k]
    else:
        r = ti.pow(gamma, ti.f32(k))
    return r


@ti.func
def lazy_value(val: ti.template(), stamp: ti.template(), table: ti.template(), b: ti.i32, c: ti.i32,
               t: ti.i32, gamma: ti.f32) -> ti.f32:
    return val[b, c] * decay(table, b, t - stamp[b, c], gamma)


@ti.func
def lazy_deposit(val: ti.template(), stamp: ti.template(), table: ti.template(), b: ti.i32, c: ti.i32,
                 t: ti.i32, gamma: ti.f32):
    """A unit deposit at tick t, before that tick's evaporation."""
    # One load and one store per field: in the fused tick kernel the optimiser cannot be relied on to
    # merge repeated accesses (it measurably gives up in a function that size).
    t0 = stamp[b, c]
    v = val[b, c]
    if t0 != t:
        v *= decay(table, b, t - t0, gamma)
        stamp[b, c] = t
    val[b, c] = v + gamma
