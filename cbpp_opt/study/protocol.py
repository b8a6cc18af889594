"""The paper's experiment protocol (section 7) as a staged study: ``cbpp compare --config`` a TOML
file with ``protocol = "paper"`` (``studies/paper.toml``).

1. **On-line methods first.** APF for every coverage parameter ``C`` (Fig. 17) and Dijkstra on
   each base instance; the exact solver proves the base optimum.
2. **Their costs become the GAs' budgets.** For every APF and Dijkstra path, an instance variant
   ``NAME@METHOD`` with ``eps_l = f_l`` and ``eps_s = f_s`` of that path; ABE and NBE run on it
   over seeds (Table III compares them with Dijkstra there), and the exact solver gives its gaps. A variant whose ``f_l`` is below the
   lattice ``d_min`` (APF flies diagonals) admits no lattice path and is skipped, and said so.
3. **Sweeps** (Fig. 15-16): ABE over ``N_l`` x ``eps_s``, NBE over ``N_l`` (Table I's variable
   parameters), ``eps_l = (1 + N_l) d_min``; the exact solver on every point gives the
   epsilon-constraint Pareto front and the GAs' gaps there.
4. **Equal costs** (Table II, Fig. 19): at each ``N_l`` point with ``eps_s = pi/2``, NBE runs with
   ``eps_l`` and ``eps_s`` set to the largest ``f_l`` and ``f_s`` of ABE's feasible runs there
   ("first we get ABE results and then set eps_l and eps_s in NBE"), so that every ABE run fits
   NBE's budget; ABE and NBE are then compared by Welch t-tests over seeds. The exact solver runs
   on these variants too, so that every GA row of the protocol has a gap: ABE's against the
   lattice optimum, NBE's against the any-angle bound (``anyangle-bound``, run wherever NBE runs).

Stages read the previous stages' rows from ``results.csv`` (those of the same instance content:
column ``instance_hash``), so the protocol resumes like any study.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from ..instance import TOL, Instance
from .config import (ANYANGLE_BOUND, PAPER_GAS, PAPER_ONLINE, PaperProtocol, Study, exact_method,
                     protocol_options)
from .report import feasible_runs, welch_p
from .runner import (Run, how_to_run, instance_files, instance_hash, load_study_instance, make_run,
                     naming_file, run_study, variant_key)
from .store import read_results


def _runs_for(inst: Instance, methods: list[str], study: Study, tag: dict, params=None,
              seeds: bool = True, notes: list[str] | None = None, base: str = "") -> list[Run]:
    """The runs of ``methods`` on ``inst``, a variant of the study's instance of short hash
    ``base``; a 4-move method on an 8-move instance solves its 4-move restriction
    (:func:`cbpp_opt.study.runner.how_to_run`), and a method that cannot run there at all is said
    so in ``notes``."""
    from ..registry import get

    base = base or instance_hash(inst)
    vkey = variant_key(inst, base)
    idict = inst.to_dict()
    sweep = {k: v for k, v in tag.items() if k not in ("n_l", "eps_s")}
    out = []
    for m in methods:
        spec = get(m)
        mode, why = how_to_run(spec, inst)
        if mode is None:
            if notes is not None:
                notes.append(f"{m} not run on {inst.name}: {why}.")
            continue
        p = dict((params or {}).get(m, {}))
        for seed in (range(study.seeds) if spec.stochastic and seeds else [None]):
            out.append(make_run(vkey, idict, m, seed=seed, params=p, time_limit=study.time_limit,
                                n_l=tag.get("n_l"), eps_s=tag.get("eps_s"), sweep=sweep,
                                solved_as=mode, instance_hash=base))
    return out


def _exact_run(inst: Instance, study: Study, base: str = "") -> list[Run]:
    """The exact solver's run (phase 0) on ``inst``, where it runs as given (a proof about the
    4-move restriction is none about ``inst``: :func:`~cbpp_opt.study.runner.how_to_run`)."""
    from .runner import within_exact_size
    from ..registry import get

    ex = exact_method(study)
    if not ex or not within_exact_size(inst, study) or how_to_run(get(ex), inst)[0] != "":
        return []
    base = base or instance_hash(inst)
    vkey = variant_key(inst, base)
    return [make_run(vkey, inst.to_dict(), ex, phase=0, time_limit=study.exact_time_limit,
                     params=study.params.get(ex), instance_hash=base)]


def _anyangle_run(inst: Instance, study: Study, base: str = "", methods=("nbe",)) -> list[Run]:
    """The any-angle bound's run (phase 0) on a variant where the any-angle ``methods`` (NBE, APF)
    run, so that their rows get ``gap_kind = "anyangle-bound"`` (their problem is the any-angle
    one; the lattice optimum is no bound on it), by the rule of
    :func:`~cbpp_opt.study.runner.anyangle_reference`."""
    from .runner import anyangle_reference

    if not anyangle_reference(study, list(methods), inst):
        return []
    base = base or instance_hash(inst)
    vkey = variant_key(inst, base)
    return [make_run(vkey, inst.to_dict(), ANYANGLE_BOUND, phase=0,
                     params=study.params.get(ANYANGLE_BOUND), instance_hash=base)]


def _cost_variant(base: Instance, row: pd.Series, tag: str) -> Instance | None:
    f_l, f_s = float(row["length"]), float(row["smoothness"])
    if f_l < base.d_min - TOL:
        return None
    return base.with_(name=f"{base.name}@{tag}", eps_length=f_l + 1e-9,
                      eps_smoothness=min(math.pi, f_s + 1e-9))


def run_paper_protocol(study: Study, opts: PaperProtocol, jobs: int | None = None,
                       scheduler: str | None = None, progress: bool = True) -> tuple[Path, list[str]]:
    """Run (or resume) the protocol; returns results.csv and notes on skipped variants."""
    files = instance_files(study.instances)
    bases = [load_study_instance(p) for p in files]
    for path, b in zip(files, bases):  # stage 3's budgets, checked before any stage runs
        with naming_file(path):
            for n_l in opts.n_l:
                b.eps_length_at(n_l)
    ga = [m for m in PAPER_GAS if m in _names()]
    notes: list[str] = []
    # [paper] ga_params win over the study's [params], key by key
    ga_params = {m: {**study.params.get(m, {}), **opts.ga_params.get(m, {})}
                 for m in set(study.params) | set(opts.ga_params)}

    def go(runs: list[Run]) -> pd.DataFrame:
        path = run_study(study, jobs=jobs, scheduler=scheduler, progress=progress, runs=runs)
        # names as written: the stages pick rows by name and instance_hash
        return read_results(path, label_instances=False)

    def of(df: pd.DataFrame, b: Instance, name: str) -> pd.Series:
        """The rows of variant ``name`` of base ``b`` (not those of another content of b's name)."""
        return (df["instance"] == name) & (df["instance_hash"] == hashes[id(b)])

    hashes = {id(b): instance_hash(b) for b in bases}

    # stage 1: on-line methods, exact base optimum
    runs: list[Run] = []
    for b in bases:
        h = hashes[id(b)]
        runs += _exact_run(b, study, h)
        if opts.apf_C and "apf" in _names():
            runs += _anyangle_run(b, study, h, methods=("apf",))  # APF flies any-angle paths
        for c in opts.apf_C:
            runs += _runs_for(b, ["apf"], study, {"stage": 1, "C": c},
                              {"apf": {**study.params.get("apf", {}), "C": c}}, notes=notes, base=h)
        runs += _runs_for(b, [m for m in PAPER_ONLINE if m != "apf"], study, {"stage": 1},
                          study.params, notes=notes, base=h)
    df = go(runs)

    # stage 2: GAs at the on-line methods' costs
    runs = []
    for b in bases:
        h = hashes[id(b)]
        online = df[of(df, b, b.name) & df["method"].isin(["apf", "dijkstra"])
                    & df["path"].notna()]
        for _, row in online.iterrows():
            sweep = json.loads(row["sweep"]) if isinstance(row["sweep"], str) else {}
            tag = row["method"] + (f"-C{sweep['C']:g}" if "C" in sweep else "")
            v = _cost_variant(b, row, tag)
            if v is None:
                notes.append(f"{b.name}@{tag}: f_l = {row['length']:.3f} is below the lattice "
                             f"d_min = {b.d_min:g}; no lattice path fits, the GAs were not run there.")
                continue
            runs += _exact_run(v, study, h)  # every GA row gets its gap
            if "nbe" in ga:
                runs += _anyangle_run(v, study, h)
            runs += _runs_for(v, ga, study, {"stage": 2, "costs_of": tag}, ga_params, notes=notes,
                              base=h)
    df = go(runs)

    # stage 3: sweeps of N_l (both GAs) and eps_s (ABE)
    runs = []
    for b in bases:
        h = hashes[id(b)]
        for n_l in opts.n_l:
            for eps_s in opts.eps_s:
                v = b.with_(name=f"{b.name}@sweep", eps_length=b.eps_length_at(n_l),
                            eps_smoothness=eps_s)
                runs += _exact_run(v, study, h)  # the exact front, and the GAs' gaps on it
                ms = [m for m in ga if m == "abe" or abs(eps_s - math.pi / 2) < 1e-9]
                if "nbe" in ms:
                    runs += _anyangle_run(v, study, h)
                runs += _runs_for(v, ms, study, {"stage": 3, "n_l": n_l, "eps_s": eps_s}, ga_params,
                                  notes=notes, base=h)
    df = go(runs)

    # stage 4: NBE at ABE's costs
    runs = []
    if {"abe", "nbe"} <= set(ga):
        for b in bases:
            for n_l in opts.n_l:
                a = df[of(df, b, f"{b.name}@sweep") & (df["method"] == "abe")
                       & (df["n_l"].round(9) == round(n_l, 9))
                       & ((df["eps_s_sweep"] - math.pi / 2).abs() < 1e-9)]
                a = feasible_runs(a)
                if a.empty:
                    notes.append(f"{b.name} N_l={n_l:g}: no feasible ABE run, no equal-cost NBE run.")
                    continue
                v = b.with_(name=f"{b.name}@abe-cost", eps_length=float(a["length"].max()) + 1e-9,
                            eps_smoothness=min(math.pi, float(a["smoothness"].max()) + 1e-9))
                runs += _exact_run(v, study, hashes[id(b)])
                runs += _anyangle_run(v, study, hashes[id(b)])  # NBE's gap at ABE's costs
                runs += _runs_for(v, ["nbe"], study, {"stage": 4, "n_l": n_l}, ga_params,
                                  notes=notes, base=hashes[id(b)])
    go(runs)
    return Path(study.out) / "results.csv", notes


def _names() -> set[str]:
    from ..registry import methods

    return {m.name for m in methods()}


def _stage(df: pd.DataFrame) -> pd.Series:
    return df["sweep"].fillna("{}").map(lambda s: json.loads(s).get("stage"))


def equal_cost_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table II: ABE (sweep, eps_s = pi/2) against NBE at ABE's costs, per instance and N_l
    (feasible runs)."""
    df = feasible_runs(df)
    st = _stage(df)
    rows = []
    abe = df[(st == 3) & (df["method"] == "abe") & ((df["eps_s_sweep"] - math.pi / 2).abs() < 1e-9)]
    nbe = df[(st == 4) & (df["method"] == "nbe")]
    for (inst, n_l), a in abe.groupby([abe["instance"].str.replace("@sweep", ""), "n_l"]):
        n = nbe[(nbe["instance"] == f"{inst}@abe-cost") & (nbe["n_l"].round(9) == round(n_l, 9))]
        if n.empty:
            continue
        rows.append({"instance": inst, "N_l": n_l,
                     "abe_f_c": a["coverage"].mean(), "nbe_f_c": n["coverage"].mean(),
                     "abe_f_R": a["rise"].mean(), "nbe_f_R": n["rise"].mean(),
                     "abe_f_l": a["length"].mean(), "nbe_f_l": n["length"].mean(),
                     "abe_f_s": a["smoothness"].mean(), "nbe_f_s": n["smoothness"].mean(),
                     "p_f_c": welch_p(a["coverage"], n["coverage"]),
                     "p_f_R": welch_p(a["rise"], n["rise"])})
    return pd.DataFrame(rows)


def dijkstra_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table III: Dijkstra, and ABE / NBE at Dijkstra's costs, with one-sample t-tests (feasible
    runs)."""
    df = feasible_runs(df)
    rows = []
    for inst, d in df[(df["method"] == "dijkstra") & (_stage(df) == 1)].groupby("instance"):
        dv = d.iloc[0]
        rows.append({"instance": inst, "method": "dijkstra", "f_c": dv["coverage"],
                     "f_R": dv["rise"], "gap": dv["gap"], "p_f_c": None, "p_f_R": None})
        for m in ("abe", "nbe"):
            g = df[(df["instance"] == f"{inst}@dijkstra") & (df["method"] == m)]
            if g.empty:
                continue
            rows.append({"instance": inst, "method": m, "f_c": g["coverage"].mean(),
                         "f_R": g["rise"].mean(), "gap": g["gap"].mean(),
                         "p_f_c": welch_p(g["coverage"], [dv["coverage"]]),
                         "p_f_R": welch_p(g["rise"], [dv["rise"]])})
    return pd.DataFrame(rows)


def protocol_sections(df: pd.DataFrame, notes: list[str]) -> str:
    parts = ["## Paper protocol: ABE and NBE at equal costs (Table II)\n",
             "NBE's `eps_l`, `eps_s` are the largest `f_l`, `f_s` of ABE's feasible runs at that "
             "point; p-values of Welch's t-test over seeds.\n",
             _md(equal_cost_table(df)),
             "## Paper protocol: Dijkstra against ABE and NBE at Dijkstra's costs (Table III)\n",
             "p-values of the one-sample t-test of the GA's seeds against Dijkstra's single value.\n",
             _md(dijkstra_table(df))]
    if notes:
        parts += ["## Skipped\n", "\n".join(f"- {n}" for n in notes) + "\n"]
    return "\n".join(parts)


def _md(d: pd.DataFrame) -> str:
    return d.to_markdown(index=False, floatfmt=".4g") + "\n" if not d.empty else "_(none)_\n"


__all__ = ["PaperProtocol", "protocol_options", "run_paper_protocol", "equal_cost_table",
           "dijkstra_table", "protocol_sections"]
