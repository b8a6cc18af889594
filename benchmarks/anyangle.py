"""Benchmark of the any-angle planner and the any-angle bound (issue 12).

Instances: the four paper scenarios (``data/paper``: 11x11 Back and Forth and Squarel, the two
11x15 Fig. 4 ones; fov 3, eps_l = 28, eps_s = pi/2, 4 moves) and 30x30 Back and Forth and Squarel
instances, corner to corner, fov 3, ``N_l = 0.5`` (``eps_l = 1.5 d_min = 87``), eps_s = pi/2,
4 moves.

Part ``planner``: for every instance and seed ``0 .. --seeds - 1``, ``refine`` from ``nbe`` (its
default base) and ``anyangle``, both through ``registry.solve`` with the same ``--time-limit``
(default 60 s). The table gives the mean coverages and runtimes over the seeds and their ratio;
the last line the mean over instances of ``anyangle / refine`` (goal: at least 1.05). Every figure
is the evaluator's; the script asserts that every path is feasible.

Part ``bound``: ``anyangle-bound`` (``--bound-time`` seconds) on every instance and on the bundled
map (``data/maps/lost-person.json``), its mass and
checkpoint components, and its ratio to the best path known (the best coverage of part planner,
or of ``--known`` if given as NAME=VALUE). Goal: at most 1.10 on the 11x11 scenarios.

    python benchmarks/anyangle.py [--seeds 1] [--time-limit 60] [--only planner|bound|relaxation]
                                  [--bound-time 120] [--param KEY=VALUE ...] [--instances A,B]
                                  [--refine NAME=VALUE ...] [--no-anyangle] [--known NAME=VALUE ...]

Part ``relaxation``: a path per instance (``--path NAME=RESULT.json``, else ``anyangle`` at seed 0
for ``--time-limit``) and its own value in the checkpoint relaxation at three lattices: how much
the step model alone (no Lagrangian mixing) over-counts that path (formulations/anyangle_bound.md, 4).

``--refine`` gives refine's mean coverage of an instance, measured already (a run of
``--no-anyangle``), so that only the planner runs there.

Measured on a 2-core machine shared with other jobs (load 2-5), 60 s each, seeds 0-2; the
planner with its defaults (``lns_params = "window_max_8=12"``):

    python benchmarks/anyangle.py --only planner --no-anyangle --seeds 3
    python benchmarks/anyangle.py --only planner --seeds 3 --refine paper-bf-11x11=73.96 \
        --refine paper-bf-fig4=89.41 --refine paper-sq-11x11=70.78 --refine paper-sq-fig4=85.88 \
        --refine bf-30x30-nl0.5=298.39 --refine sq-30x30-nl0.5=317.75

| instance | refine (nbe), seeds 0-2 | median | anyangle, seeds 0-2 | median | ratio of means |
|:--|:--|--:|:--|--:|--:|
| paper-bf-11x11 | 73.94, 73.97, 73.98 | 73.97 | 75.56, 75.40, 75.34 | 75.40 | 1.020 |
| paper-bf-fig4 | 89.70, 89.29, 89.23 | 89.29 | 91.82, 90.88, 91.19 | 91.19 | 1.021 |
| paper-sq-11x11 | 70.13, 71.68, 70.53 | 70.53 | 72.18, 72.37, 71.66 | 72.18 | 1.018 |
| paper-sq-fig4 | 84.72, 87.34, 85.56 | 85.56 | 89.03, 89.06, 88.77 | 89.03 | 1.036 |
| bf-30x30-nl0.5 | 299.15, 308.74, 287.28 | 299.15 | 306.95, 308.76, 308.78 | 308.76 | 1.033 |
| sq-30x30-nl0.5 | 315.78, 319.30, 318.17 | 318.17 | 325.78, 326.32, 327.55 | 326.32 | 1.028 |

The mean of ``anyangle / refine(nbe)`` is 1.026 (of the medians 1.027), short of the 1.05 goal
(refine stops after 5-40 s; the planner uses its 60 s). With lns's own windows
(``--param lns_params=``) the same run gave 1.023 (75.23, 90.78, 71.77, 88.47, 309.00, 325.96).
Tried and measured no better (seed 0 unless said): ``lns`` restarts with new seeds filling lns's
share (1.020), ``lns_share=0.5, nbe_share=0.1`` (1.019), ``candidates=1`` (1.020 on the paper
scenarios), ``starts=1, kick_patience=40`` (1.020); an extra first stage, ``exact`` on the
4-move instance for 15% of the limit with its walk always refined (seed 0: 1.026, the same mean;
75.30, 91.81, 72.42, 88.80, 306.95, 326.03; the exact walk refined by itself for 35 s reached
312.15 on bf-30x30 and 320.17 on sq-30x30, but not within the planner's shares).

Part bound (``--only bound --bound-time 10``, the method's default limit), with the best paths
known: see formulations/anyangle_bound.md, 4. The bound is at most 1.10 times the best known path
on none of the instances (1.105 and 1.133 on the 11x11 scenarios).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys

from cbpp_opt.console import stdout_to_stderr
from cbpp_opt.datasets import paper_instances
from cbpp_opt.instance import eps_length_for, instance_from_dict
from cbpp_opt.registry import solve as _solve


def solve(*args, **kwargs):
    """``registry.solve`` with whatever the solvers print sent to stderr: stdout is the table."""
    with stdout_to_stderr():
        return _solve(*args, **kwargs)


def grid_instance(kind: str, n: int, n_l: float):
    s, g = (0, 0), (n - 1, n - 1)
    tag = "bf" if kind == "back_and_forth" else "sq"
    return instance_from_dict({"name": f"{tag}-{n}x{n}-nl{n_l:g}", "pattern": {"kind": kind, "width": n, "height": n},
                               "start": list(s), "goal": list(g), "fov": 3,
                               "eps_length": eps_length_for(s, g, 4, n_l),
                               "eps_smoothness": math.pi / 2, "moves": 4})


def instances():
    out = sorted(paper_instances(), key=lambda i: i.name)
    return out + [grid_instance("back_and_forth", 30, 0.5), grid_instance("squarel", 30, 0.5)]


def bundled_map():
    """The bundled map (``data/maps/lost-person.json``, 40x30): part bound reports its ratio too."""
    from pathlib import Path

    from cbpp_opt.instance import load_instance

    return load_instance(Path(__file__).resolve().parent.parent / "data" / "maps" / "lost-person.json")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--bound-time", type=float, default=120.0)
    ap.add_argument("--only", choices=["planner", "bound", "relaxation"])
    ap.add_argument("--path", action="append", default=[],
                    help="part relaxation: a result JSON with the path of an instance, NAME=FILE")
    ap.add_argument("--param", action="append", default=[], help="anyangle parameter KEY=VALUE")
    ap.add_argument("--known", action="append", default=[], help="best known coverage NAME=VALUE")
    ap.add_argument("--instances", default="", help="comma-separated instance names (default all)")
    ap.add_argument("--refine", action="append", default=[],
                    help="mean coverage of refine (nbe) NAME=VALUE, measured already: refine is not run "
                         "on that instance")
    ap.add_argument("--no-anyangle", action="store_true", help="part planner runs refine only")
    ap.add_argument("--pixels", default="1,4",
                    help="part relaxation: pixels per cell side of the count-once rule, comma-separated")
    a = ap.parse_args(argv)
    extra = dict(kv.split("=", 1) for kv in a.param)
    known = {k: float(v) for k, v in (kv.split("=", 1) for kv in a.known)}
    given = {k: float(v) for k, v in (kv.split("=", 1) for kv in a.refine)}
    insts = [i for i in instances() if not a.instances or i.name in a.instances.split(",")]
    if a.only == "relaxation":
        return relaxation(insts, dict(kv.split("=", 1) for kv in a.path), a.time_limit,
                          tuple(int(v) for v in a.pixels.split(",")), known)
    if a.only != "bound":
        print(f"anyangle params: {extra or 'defaults'}; time limit {a.time_limit:g} s; "
              f"seeds {a.seeds}", flush=True)
        print("| instance | refine (nbe) | s | anyangle | s | ratio | anyangle path from |")
        print("|:--|--:|--:|--:|--:|--:|:--|")
        ratios = []
        for inst in insts:
            rc, rt, ac, at, src = [], [], [], [], []
            for seed in range(a.seeds):
                if inst.name in given:
                    rc.append(given[inst.name]), rt.append(math.nan)
                else:
                    r = solve(inst, "refine", seed=seed, time_limit=a.time_limit)
                    assert r.feasible, (inst.name, seed, r.message)
                    rc.append(r.coverage), rt.append(r.runtime_s)
                    known[inst.name] = max(known.get(inst.name, 0.0), r.coverage)
                if a.no_anyangle:
                    print(f"  {inst.name} seed {seed}: refine {rc[-1]:.3f}", file=sys.stderr, flush=True)
                    continue
                p = solve(inst, "anyangle", seed=seed, time_limit=a.time_limit, params=extra)
                assert p.feasible, (inst.name, seed, p.message)
                ac.append(p.coverage), at.append(p.runtime_s)
                src.append(p.message.split(";")[0].removeprefix("best: ").split(" (")[0])
                known[inst.name] = max(known.get(inst.name, 0.0), p.coverage)
                print(f"  {inst.name} seed {seed}: refine {rc[-1]:.3f}, anyangle {p.coverage:.3f} "
                      f"({p.message[:160]})", file=sys.stderr, flush=True)
            if a.no_anyangle:
                print(f"| {inst.name} | {statistics.mean(rc):.2f} | {statistics.mean(rt):.1f} | | | | |",
                      flush=True)
                continue
            ratio = statistics.mean(ac) / statistics.mean(rc)
            ratios.append(ratio)
            print(f"| {inst.name} | {statistics.mean(rc):.2f} | {statistics.mean(rt):.1f} | "
                  f"{statistics.mean(ac):.2f} | {statistics.mean(at):.1f} | {ratio:.3f} | "
                  f"{', '.join(sorted(set(src)))} |", flush=True)
        if ratios:
            print(f"\nmean over instances of anyangle / refine(nbe): {statistics.mean(ratios):.3f} "
                  "(goal >= 1.05)")
    if a.only not in ("planner", "relaxation"):
        print("\n| instance | bound | mass | slice | checkpoint | s | best known | bound / best |")
        print("|:--|--:|--:|--:|--:|--:|--:|--:|")
        lost = bundled_map()
        for inst in insts + [lost] * (not a.instances or lost.name in a.instances.split(",")):
            b = solve(inst, "anyangle-bound", time_limit=a.bound_time)
            parts = dict(kv.split(" ", 1) for kv in b.message.split(", ") if " " in kv)
            best = max(known.get(inst.name, 0.0), b.coverage)
            print(f"| {inst.name} | {b.bound:.2f} | {parts.get('mass', '')} | {parts.get('slice', '')} "
                  f"| {parts.get('checkpoint', '')} "
                  f"| {b.runtime_s:.1f} | {best:.2f} | {b.bound / best:.3f} |", flush=True)
    return 0


#: (1/h, g/h) of part relaxation: the default lattice, and finer ones with the same g = 1/2
RELAXATION_GRIDS = ((4, 2), (8, 4), (16, 8))


def relaxation(insts, paths: dict, time_limit: float, pixels=(1, 4), known=None) -> int:
    """Part relaxation: one good path per instance (a result file, or ``anyangle`` with seed 0),
    and its own value in the checkpoint relaxation (``CheckpointProgram.path_relaxation``) on each
    lattice of :data:`RELAXATION_GRIDS`, with each cell, or each pixel of ``1/p`` of a cell, counted
    once (``pixels``). An integral search over the relaxation's walks (no Lagrangian mixing) could
    prove no bound below the largest of these values over all paths: the last column divides the
    smallest by the best path known (``known``, else the path itself)."""
    import json

    from cbpp_opt.engines.anyangle_relaxations import CheckpointProgram
    from cbpp_opt.evaluate import evaluate

    known = known or {}
    cols = [(s, t, p) for s, t in RELAXATION_GRIDS for p in pixels]
    heads = " | ".join(f"h = 1/{s}, {p}x{p} px" for s, t, p in cols)
    print(f"g = 1/2 throughout; pixels per cell side {pixels}")
    print(f"| instance | path | {heads} | smallest / path | smallest / best known |")
    print("|:--|--:|" + "--:|" * len(cols) + "--:|--:|")
    for inst in insts:
        if inst.name in paths:
            with open(paths[inst.name]) as fh:
                path = json.load(fh)["path"]
        else:
            path = solve(inst, "anyangle", seed=0, time_limit=time_limit).path
        m = evaluate(inst, path)
        assert m.feasible, inst.name
        vals = [CheckpointProgram(inst, s, t).path_relaxation(path, p) for s, t, p in cols]
        best = max(known.get(inst.name, m.coverage), m.coverage)
        print(f"| {inst.name} | {m.coverage:.2f} | " + " | ".join(f"{v:.2f}" for v in vals)
              + f" | {min(vals) / m.coverage:.3f} | {min(vals) / best:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
