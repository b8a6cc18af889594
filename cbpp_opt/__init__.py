"""cbpp-opt: constrained coverage-based path planning (Ahmadi, Kebriaei, Moradi).

Maximise the coverage ``f_c`` of a UAV path from S to G subject to ``f_l <= eps_l`` and
``f_s <= eps_s`` (the epsilon-constraint model, paper eq. 11), exactly and with the paper's
heuristics, every figure scored by one evaluator.

>>> from cbpp_opt import instance_from_dict, evaluate
>>> inst = instance_from_dict({"weights": [[1.0] * 3] * 3, "start": [0, 0], "goal": [2, 2],
...                            "fov": 1, "eps_length": 4, "eps_smoothness": 1.5707963267948966})
>>> evaluate(inst, [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]]).coverage
5.0
"""

from .errors import CbppError, InputError, SolverError
from .evaluate import Metrics, evaluate, evaluate_batch, lattice_batch, swept_fraction
from .instance import Instance, eps_length_for, instance_from_dict, load_instance, save_instance
from .registry import MethodSpec, register, solve
from .registry import methods as list_methods  # cbpp_opt.methods is the subpackage
from .result import Result

__version__ = "0.1.0"

__all__ = ["CbppError", "InputError", "SolverError", "Instance", "Metrics", "Result", "evaluate",
           "evaluate_batch", "lattice_batch", "swept_fraction", "eps_length_for",
           "instance_from_dict", "load_instance", "save_instance", "list_methods", "solve",
           "MethodSpec", "register", "plot_path"]


def __getattr__(name: str):
    # plot_path is imported on first use: importing cbpp_opt must not import matplotlib
    if name == "plot_path":
        from .study.plots import plot_path

        return plot_path
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
