"""Counter-based random numbers: a value is a pure function of its key, never of thread scheduling.

Keys are (seed, robot, tick, stream). The environment is identified by its seed, so a batched run of
several seeds draws exactly what the same seeds draw one by one.
"""

import taichi as ti

STREAM_PLACEMENT = 1
STREAM_HEADING = 2
STREAM_WALK = 3


@ti.func
def mix32(x: ti.u32) -> ti.u32:
    # lowbias32 finaliser (Wellons): full avalanche, cheap on the CPU.
    x ^= x >> 16
    x *= ti.u32(0x7FEB352D)
    x ^= x >> 15
    x *= ti.u32(0x846CA68B)
    x ^= x >> 16
    return x


@ti.func
def hash4(seed: ti.i32, robot: ti.i32, tick: ti.i32, stream: ti.i32) -> ti.u32:
    h = mix32(ti.u32(seed) ^ ti.u32(0x9E3779B9))
    h = mix32(h ^ ti.u32(robot))
    h = mix32(h ^ ti.u32(tick))
    return mix32(h ^ (ti.u32(stream) * ti.u32(0x85EBCA6B)))


@ti.func
def uniform(seed: ti.i32, robot: ti.i32, tick: ti.i32, stream: ti.i32) -> ti.f32:
    """Uniform in [0, 1), 24 bits."""
    return ti.f32(hash4(seed, robot, tick, stream) >> 8) * (1.0 / 16777216.0)
