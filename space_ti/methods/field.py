"""The three methods that differ only in which field terms they weigh (paper, Method, last paragraph)."""

from space_ti.methods.base import Method
from space_ti.methods.bases import BASES


class Space(Method):
    name = "space"
    description = "SPACE: frontier distance + explore pheromone + density (all three field terms)"
    parameters = ("w_f", "w_e", "w_rho", "gamma_e", "gamma_rho")
    uses = BASES["space"]


class Frontier(Method):
    name = "frontier"
    description = "greedy nearest frontier: descend D_f only (w_e = w_rho = 0)"
    parameters = ("w_f",)
    uses = BASES["frontier"]


class Mmpf(Method):
    name = "mmpf"
    description = "MMPF-style dispersion: frontier distance + density, no explore pheromone (w_e = 0)"
    parameters = ("w_f", "w_rho", "gamma_rho")
    uses = BASES["density"]
