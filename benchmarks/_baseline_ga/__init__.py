"""A frozen copy of the genetic algorithms as they were before issue 22 (``main`` at commit
96dfd28, ``cbpp_opt/engines/ga.py``, ``methods/abe.py``, ``methods/nbe.py``; only the imports are
made absolute), run by ``benchmarks/heuristics.py``, ``scaling.py`` and ``ga_quality.py`` beside
the current code, so that "how much faster" and "as good" are measured in the same run on the
same machine. It uses the current evaluator: the comparison is of the GA code alone.
Not part of the package; do not edit (it is the reference)."""
