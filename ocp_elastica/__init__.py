"""ocp-elastica: equilibria of planar elastic rods as arc-length optimal control problems."""

from .collocation import Mesh
from .rod import Rod
from .scene import Inadmissible, Scene, SceneError, catalogue, load
from .solution import Solution
from .solver import NoEquilibrium, SolveError, solve

__all__ = [
    "Inadmissible",
    "Mesh",
    "NoEquilibrium",
    "Rod",
    "Scene",
    "SceneError",
    "Solution",
    "SolveError",
    "catalogue",
    "load",
    "solve",
]
__version__ = "0.1.0"
