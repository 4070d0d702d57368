"""The lane method's own parameters (Taichi-free: `space_ti.config` collects them into SimConfig)."""

from space_ti.methods.bases import base_param
from space_ti.parameters import param

PARAMETERS = {
    "w_t": param(1.0, "1", 0.0, 100.0, hot=True, doc="handed tangential (right-sidestep) weight"),
    # SPACE's terms: the reading whose sweep keeps lane within 25 % of SPACE, as in Table I (README, "The
    # baselines' readings").
    "lane_base": base_param("lane", "the handed tangential term", "space"),
}
