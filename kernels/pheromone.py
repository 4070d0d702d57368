"""Explore pheromone phi_e and density rho, evaporating without touching every cell each tick.

A field is stored scaled: the value of cell c at tick t is val[c] * gamma^(t - base), with one base tick per
environment. A unit deposit at tick t (eqs. 1-2: deposit, then evaporate, phi_t = gamma (phi_{t-1} + d_t))
adds gamma^(1 + base - t) to val[c]: one add per visible cell, no per-cell stamp to read or write. The
weights grow as the base ages, so before they could overflow float32 the base moves up to the present
(`rebase`): one pass over the grid every few thousand ticks at gamma = 0.99.
"""

import numpy as np
import taichi as ti

from space_ti.kernels.state import POW_TABLE

# Rebase once gamma^age drops below this: deposit weights stay below 1e20, and a cell's value, at most
# (robots per tick) * weight / (1 - gamma), stays far from float32's 3.4e38.
REBASE_BELOW = 1e-20
F32_TINY = 1.1754944e-38  # smallest normal float32: smaller rebased values are flushed to 0, not denormal


@ti.func
def decay(table: ti.template(), b: ti.i32, k: ti.i32, gamma: ti.f32) -> ti.f32:
    r = ti.f32(0.0)
    if k < POW_TABLE:
        r = table[b, k]
    else:
        r = ti.pow(gamma, ti.f32(k))
    return r


@ti.func
def field_value(val: ti.template(), base: ti.template(), table: ti.template(), b: ti.i32, c: ti.i32,
                t: ti.i32, gamma: ti.f32) -> ti.f32:
    return val[b, c] * decay(table, b, t - base[b], gamma)


@ti.func
def deposit_weight(base: ti.template(), table: ti.template(), b: ti.i32, t: ti.i32, gamma: ti.f32) -> ti.f32:
    """What a unit deposit at tick t adds to a stored value."""
    return gamma / decay(table, b, t - base[b], gamma)


@ti.func
def rebase(val: ti.template(), base: ti.template(), table: ti.template(), b: ti.i32, t: ti.i32,
           gamma: ti.f32, cells: ti.i32):
    """Move environment b's base to tick t, leaving every value unchanged."""
    s = decay(table, b, t - base[b], gamma)
    for c in range(cells):
        v = val[b, c] * s
        if v < F32_TINY:
            v = 0.0
        val[b, c] = v
    base[b] = t


@ti.func
def rebase_if_due(val: ti.template(), base: ti.template(), table: ti.template(), b: ti.i32, t: ti.i32,
                  gamma: ti.f32, cells: ti.i32):
    age = t - base[b]
    if age >= POW_TABLE - 1 or decay(table, b, age, gamma) < REBASE_BELOW:
        rebase(val, base, table, b, t, gamma, cells)


def field_now(val: np.ndarray, base: int, table: np.ndarray, gamma: float, t: int) -> np.ndarray:
    """A field's values at tick t from one environment's stored values, rounded as the kernels round them
    (one float32 product with the same gamma^k table)."""
    age = t - int(base)
    s = table[age] if age < len(table) else np.power(np.float32(gamma), np.float32(age))
    return (val * np.float32(s)).astype(np.float32)
