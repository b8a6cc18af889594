"""Fuzzing ``cbpp solve`` with mutated instance files (issue 13, item 6).

From a valid instance, hypothesis mutates keys (deleted, renamed, added), types (strings, lists,
objects, booleans, null), numbers (huge, 400-digit, negative, NaN, infinite, tiny) and nesting, and
writes the JSON; ``cbpp_opt.cli.main(["solve", path, "--method", m, "--time-limit", "1"])`` with a
cheap method must exit 0 or 2, with one line on stderr for 2, and never raise (a traceback).
"""

import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings, strategies as st

from cbpp_opt.cli import main

VALID = {"name": "fuzz", "weights": [[1.0, 0.5, 0.0, 0.25], [0.75, 1.0, 0.5, 0.0],
                                     [0.0, 0.25, 1.0, 0.5], [0.5, 0.0, 0.75, 1.0]],
         "start": [0, 0], "goal": [3, 3], "fov": 3, "eps_length": 9.0,
         "eps_smoothness": math.pi / 2, "moves": 4}
KEYS = sorted(VALID) + ["pattern", "geo", "colour", ""]
METHODS = ["shortest", "dijkstra", "apf", "abe"]

numbers = st.one_of(
    st.integers(-10, 10), st.integers(-(10 ** 30), 10 ** 30), st.just(10 ** 400), st.just(-(10 ** 400)),
    st.just(10 ** 12 + 1), st.floats(allow_nan=True, allow_infinity=True), st.just(1e308),
    st.just(-1e-300), st.just(4001), st.just(1e6))
leaves = st.one_of(numbers, st.booleans(), st.none(), st.text(max_size=6))
values = st.recursive(leaves, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS + ["kind", "width", "height"]),
                                                 inner, max_size=3)), max_leaves=12)


def _mutate(data: dict, draw) -> dict:
    d = json.loads(json.dumps(data))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["set", "delete", "rename", "weight", "point", "nest", "pattern"]))
        key = draw(st.sampled_from(KEYS))
        if kind == "set":
            d[key] = draw(values)
        elif kind == "delete":
            d.pop(key, None)
        elif kind == "rename" and key in d:
            d[draw(st.sampled_from(KEYS))] = d.pop(key)
        elif kind == "weight" and isinstance(d.get("weights"), list) and d["weights"]:
            row = draw(st.integers(0, len(d["weights"]) - 1))
            if isinstance(d["weights"][row], list) and d["weights"][row]:
                col = draw(st.integers(0, len(d["weights"][row]) - 1))
                d["weights"][row][col] = draw(values)
            else:
                d["weights"][row] = draw(values)
        elif kind == "point":
            d[draw(st.sampled_from(["start", "goal"]))] = [draw(numbers), draw(numbers)]
        elif kind == "nest":
            d[key] = [[[draw(values)]]]
        elif kind == "pattern":
            d.pop("weights", None)
            d["pattern"] = {"kind": draw(st.sampled_from(["squarel", "back_and_forth", "zigzag"])),
                            "width": draw(numbers), "height": draw(numbers)}
    return d


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), method=st.sampled_from(METHODS))
def test_mutated_instances_exit_0_or_2_never_a_traceback(data, method):
    d = _mutate(VALID, data.draw)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "i.json"
        path.write_text(json.dumps(d, allow_nan=True))
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["solve", str(path), "--method", method, "--time-limit", "1", "--seed", "0"])
    assert code in (0, 2), (code, err.getvalue())
    assert "Traceback" not in err.getvalue()
    if code == 2:
        assert out.getvalue() == "" and len(err.getvalue().strip().splitlines()) == 1
    else:
        r = json.loads(out.getvalue())
        assert r["method"] == method and r["status"] != "error", r["message"]
