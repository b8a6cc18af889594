import json

from cbpp_opt.datasets import paper_instances, suite_instances
from cbpp_opt.instance import load_instance
from helpers import ROOT


def test_committed_data_equals_generated():
    for sub, insts in (("paper", paper_instances()), ("suite", suite_instances())):
        files = sorted((ROOT / "data" / sub).glob("*.json"))
        assert sorted(f.stem for f in files) == sorted(i.name for i in insts)
        for inst in insts:
            on_disk = json.loads((ROOT / "data" / sub / f"{inst.name}.json").read_text())
            assert on_disk == json.loads(json.dumps(inst.to_dict()))


def test_suite_covers_the_issue_grid():
    insts = [load_instance(p) for p in sorted((ROOT / "data" / "suite").glob("*.json"))]
    assert len(insts) >= 12
    assert {i.width for i in insts} == set(range(5, 11))
    assert {i.moves for i in insts} == {4, 8}
    assert {round(i.eps_smoothness, 6) for i in insts} == {0.785398, 1.570796, 3.141593}
    assert {i.pattern["kind"] for i in insts} == {"back_and_forth", "squarel"}
    n_l = {round(i.eps_length / i.d_min - 1, 6) for i in insts}
    assert n_l == {0.2, 0.5, 1.0}


def test_paper_scenarios():
    insts = {i.name: i for i in paper_instances()}
    for name in ("paper-bf-11x11", "paper-sq-11x11"):
        i = insts[name]
        assert (i.width, i.height, i.eps_length, i.fov) == (11, 11, 28.0, 3)
    assert insts["paper-bf-fig4"].start == (6, 3) and insts["paper-bf-fig4"].goal == (4, 13)
