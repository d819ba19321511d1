"""ocp-elastica: equilibria of planar elastic rods as arc-length optimal control problems."""

from .collocation import Mesh
from .errors import ExpressionError, Inadmissible, NoEquilibrium, SceneError, SolveError
from .rod import Rod
from .scene import Scene, catalogue, load
from .solution import Solution
from .solver import solve

__all__ = [
    "ExpressionError",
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
