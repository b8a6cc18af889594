"""Shared test helpers (pytest's default import mode puts tests/ on sys.path)."""

import math
from pathlib import Path

from hypothesis import strategies as st

from cbpp_opt.instance import instance_from_dict

ROOT = Path(__file__).resolve().parents[1]


def make_instance(width=7, height=7, weights=None, pattern=None, start=(0, 0), goal=None, fov=3,
                  eps_length=None, eps_smoothness=math.pi, moves=4, name="t"):
    goal = goal if goal is not None else (width - 1, height - 1)
    d = {"name": name, "start": list(start), "goal": list(goal), "fov": fov,
         "eps_smoothness": eps_smoothness, "moves": moves,
         "eps_length": eps_length if eps_length is not None else 4.0 * (width + height)}
    if pattern is not None:
        d["pattern"] = {"kind": pattern, "width": width, "height": height}
    else:
        d["weights"] = weights if weights is not None else [[1.0] * width for _ in range(height)]
    return instance_from_dict(d)


def grid_problems(max_side: int):
    """Hypothesis strategy of ``(width, height, start, goal)`` with sides 2..max_side."""
    cell = lambda w, h: st.tuples(st.integers(0, w - 1), st.integers(0, h - 1))  # noqa: E731
    return st.tuples(st.integers(2, max_side), st.integers(2, max_side)).flatmap(
        lambda wh: st.tuples(st.just(wh[0]), st.just(wh[1]), cell(*wh), cell(*wh)))


def apply_operator_repeatedly(op, ctx, pop: list, rng, rounds: int):
    """Apply a GA operator ``rounds`` times to random parents of ``pop`` and yield every candidate
    child; each round's first child joins ``pop``, so later rounds work on offspring too."""
    for _ in range(rounds):
        parents = [pop[int(rng.integers(len(pop)))] for _ in range(op.arity)]
        groups = op.fn(ctx, parents, rng)
        assert groups and all(groups)
        for grp in groups:
            yield from grp
        pop.append(groups[0][0])


def run_cli(capsys, *argv):
    """``cbpp ARGV...`` through the real entry point (:func:`cbpp_opt.cli.main`: InputError ->
    one line and exit 2); returns (exit code, stdout, stderr)."""
    from cbpp_opt.cli import main

    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err
