"""The MinPos allocation's own parameters (Taichi-free: `space_ti.config` collects them into SimConfig)."""

from space_ti.methods.bases import base_param
from space_ti.parameters import param

PARAMETERS = {
    "alloc_clusters": param(8, "1", 1, 16, whole=True,
                            doc="frontier clusters kept per update (the largest; smaller ones merge into the nearest)"),
    # MMPF's terms: the reading whose sweep matches Table I's MinPos = MMPF (README, "The baselines' readings").
    "alloc_base": base_param("alloc", "the allocation (its cluster field stands for D_f)", "density"),
}
