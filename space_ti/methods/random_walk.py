"""Correlated random walk: the guidance is a unit vector along a desired heading that turns by a
wrapped-Cauchy angle every tick. No field term enters; the shared reactive layer still keeps robots off
walls and each other, so the walk is the floor the coordinated methods are measured against.
"""

import math

import taichi as ti

from space_ti.kernels.rng import STREAM_WALK, uniform
from space_ti.kernels.state import D_ROBOTS, P
from space_ti.methods.base import Method


@ti.func
def wrapped_cauchy(u: ti.f32, rho: ti.f32) -> ti.f32:
    """Inverse CDF of the wrapped Cauchy distribution on (-pi, pi], whose E[cos] is rho: a closed form,
    so one uniform draw gives one turning angle and the walk stays a pure function of its RNG keys."""
    return 2.0 * ti.atan2((1.0 - rho) * ti.tan(math.pi * (u - 0.5)), 1.0 + rho)


@ti.data_oriented
class RandomWalk(Method):
    name = "random"
    description = "correlated random walk: heading persistence with wrapped-Cauchy turns, no field guidance"
    parameters = ("walk_persistence",)
    uses = ()

    def __init__(self, state):
        super().__init__(state)
        fb = ti.FieldsBuilder()
        self.heading = ti.field(ti.f32)
        fb.dense(ti.ij, (state.envs, state.robot_capacity)).place(self.heading)
        self._tree = fb.finalize()

    def destroy(self) -> None:
        self._tree.destroy()

    @ti.func
    def update_fields(self, st: ti.template(), b: ti.i32, t: ti.i32):
        # Tick 0 runs after the seeded start pose: the walk sets off the way the robot faces.
        if t == 0:
            for i in range(st.dims[D_ROBOTS]):
                self.heading[b, i] = st.theta[b, i]

    @ti.func
    def guidance(self, st: ti.template(), b: ti.i32, i: ti.i32, t: ti.i32) -> ti.math.vec2:
        turn = wrapped_cauchy(uniform(st.seed[b], i, t, STREAM_WALK), st.params[b, P.walk_persistence])
        h = self.heading[b, i] + turn
        # Keep the angle small so float32 rounding does not grow with the walk's winding number.
        h = ti.atan2(ti.sin(h), ti.cos(h))
        self.heading[b, i] = h
        return ti.math.vec2(ti.cos(h), ti.sin(h))
