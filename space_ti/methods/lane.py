"""Handed lane formation: the frontier guidance of `frontier`, plus the reactive layer's handed tangential
term, so two robots closing head-on both sidestep to their own right and opposing streams pass
right-to-right instead of meeting face to face in a corridor."""

from space_ti.config import SimConfig
from space_ti.methods.base import Method


class Lane(Method):
    name = "lane"
    description = "handed lane formation: descend D_f, sidestep right of a closing neighbour ahead (w_t)"
    parameters = ("w_f", "w_t")
    uses = ("w_f",)

    def weights(self, config: SimConfig) -> dict:
        return {**super().weights(config), "w_t": config.w_t}
