"""Handed lane formation: field guidance on the terms `lane_base` chooses (SPACE's three by default), plus the
reactive layer's handed tangential term, so two robots closing head-on both sidestep to their own right
and opposing streams pass right-to-right instead of meeting face to face in a corridor."""

from space_ti.config import SimConfig
from space_ti.methods.base import Method
from space_ti.methods.bases import BASES


class Lane(Method):
    name = "lane"
    description = "handed lane formation: descend the field of lane_base, sidestep right of a closing neighbour ahead (w_t)"
    parameters = ("w_f", "w_t", "lane_base")

    @classmethod
    def terms(cls, config: SimConfig) -> tuple[str, ...]:
        return BASES[config.lane_base]

    def weights(self, config: SimConfig) -> dict:
        return {**super().weights(config), "w_t": config.w_t}
