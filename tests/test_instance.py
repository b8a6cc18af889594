import copy
import json
import math

import numpy as np
import pytest

from cbpp_opt.errors import InputError
from cbpp_opt.instance import eps_length_for, instance_from_dict, load_instance, save_instance

GOOD = {"name": "t", "weights": [[1.0, 0.5, 0.0], [0.2, 0.3, 0.4]], "start": [0, 0], "goal": [2, 1],
        "fov": 3, "eps_length": 5.0, "eps_smoothness": math.pi / 2, "moves": 4}


def bad(**changes):
    d = copy.deepcopy(GOOD)
    for k, v in changes.items():
        if v is KeyError:
            d.pop(k)
        else:
            d[k] = v
    return d


def test_good_instance_and_defaults():
    inst = instance_from_dict(GOOD)
    assert (inst.width, inst.height) == (3, 2)
    assert inst.weights[1, 2] == 0.4  # weights[y][x]
    d = dict(GOOD)
    d.pop("fov"), d.pop("moves")
    inst = instance_from_dict(d)
    assert inst.fov == 3 and inst.moves == 4


@pytest.mark.parametrize("data,field", [
    (bad(extra=1), "extra"),
    (bad(fov=2), "fov"),
    (bad(fov=0), "fov"),
    (bad(fov=1.5), "fov"),
    (bad(moves=6), "moves"),
    (bad(start=[3, 0]), "start"),
    (bad(goal=[0, -1]), "goal"),
    (bad(start=[0.5, 0]), "start[0]"),
    (bad(start=[0]), "start"),
    (bad(weights=[[1.0, 1.2, 0.0], [0, 0, 0]]), "weights[0][1]"),
    (bad(weights=[[1.0, -0.1, 0.0], [0, 0, 0]]), "weights[0][1]"),
    (bad(weights=[[1.0, float("nan"), 0.0], [0, 0, 0]]), "weights[0][1]"),
    (bad(weights=[[1.0, "x", 0.0], [0, 0, 0]]), "weights[0][1]"),
    (bad(weights=[[1.0, 1.0], [0, 0, 0]]), "weights[1]"),
    (bad(weights=[]), "weights"),
    (bad(weights=KeyError), "weights"),
    (bad(pattern={"kind": "back_and_forth", "width": 3, "height": 2}), "weights"),
    (bad(eps_length=2.9), "eps_length"),
    (bad(eps_length=float("inf")), "eps_length"),
    (bad(eps_length=KeyError), "eps_length"),
    (bad(eps_smoothness=-0.1), "eps_smoothness"),
    (bad(eps_smoothness=4.0), "eps_smoothness"),
    (bad(name=""), "name"),
    (bad(name="lost\x01person"), "name"),  # a control character (ill-formed XML in KML, GPX)
    (bad(name="a\tb"), "name"),
    (bad(name="lost\nperson"), "name"),
    (bad(name="lost\ufffeperson"), "name"),
    (bad(eps_length=True), "eps_length"),
])
def test_rejections_name_the_field(data, field):
    with pytest.raises(InputError) as e:
        instance_from_dict(data)
    assert e.value.field == field
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("pattern,field", [
    ({"kind": "spiral", "width": 5, "height": 5}, "pattern.kind"),
    ({"kind": "squarel", "width": 0, "height": 5}, "pattern.width"),
    ({"kind": "squarel", "height": 5}, "pattern.width"),
    ({"kind": "squarel", "width": 5, "height": 5, "t_c": -1}, "pattern.t_c"),
    ({"kind": "squarel", "width": 5, "height": 5, "fov": 3}, "pattern.fov"),
    ("squarel", "pattern"),
])
def test_pattern_rejections(pattern, field):
    d = bad(weights=KeyError, pattern=pattern, goal=[1, 1], eps_length=10)
    with pytest.raises(InputError) as e:
        instance_from_dict(d)
    assert e.value.field == field


def test_budget_uses_octile_distance_on_8_moves():
    d = bad(weights=[[1.0] * 5] * 5, start=[0, 0], goal=[4, 4], moves=8, eps_length=4 * math.sqrt(2))
    assert instance_from_dict(d).d_min == pytest.approx(4 * math.sqrt(2))
    with pytest.raises(InputError):
        instance_from_dict(dict(d, eps_length=5.6))
    with pytest.raises(InputError):
        instance_from_dict(dict(d, moves=4))  # Manhattan 8 > 5.66


def test_round_trip(tmp_path):
    for d in (GOOD, bad(weights=KeyError, pattern={"kind": "squarel", "width": 6, "height": 4, "t_c": 5},
                        goal=[5, 3], eps_length=9)):
        inst = instance_from_dict(d)
        save_instance(inst, tmp_path / "x.json")
        back = load_instance(tmp_path / "x.json")
        assert np.array_equal(back.weights, inst.weights)
        assert back.to_dict() == inst.to_dict()


def test_load_errors(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text("{not json")
    with pytest.raises(InputError) as e:
        load_instance(p)
    assert e.value.field == "instance"
    with pytest.raises(InputError):
        load_instance(tmp_path / "missing.json")
    p.write_text(json.dumps([1, 2]))
    with pytest.raises(InputError):
        load_instance(p)


def test_name_defaults_to_file_stem(tmp_path):
    d = dict(GOOD)
    d.pop("name")
    p = tmp_path / "my-case.json"
    p.write_text(json.dumps(d))
    assert load_instance(p).name == "my-case"


def test_weights_are_read_only():
    inst = instance_from_dict(GOOD)
    with pytest.raises(ValueError):
        inst.weights[0, 0] = 0.0


@pytest.mark.parametrize("text,needle", [
    (json.dumps(GOOD).encode("utf-16"), "not UTF-8"),
    (b"[" * 100_000 + b"]" * 100_000, "too deeply"),
    (json.dumps(GOOD).replace('"eps_length": 5.0', '"eps_length": ' + "1" * 5000).encode(),
     "cannot be read"),
])
def test_unreadable_files_are_input_errors(tmp_path, text, needle):
    p = tmp_path / "inst.json"
    p.write_bytes(text)
    with pytest.raises(InputError, match=needle):
        load_instance(p)


@pytest.mark.parametrize("constant,field,needle", [
    ("Infinity", "eps_length", "must be finite, got inf"),
    ("-Infinity", "eps_length", "got -inf"),
    ("NaN", "eps_length", "got nan"),
])
def test_json_constants_are_quoted_as_written(tmp_path, constant, field, needle):
    """NaN, Infinity and -Infinity (not JSON, but Python's json writes them): the field's error
    quotes what the file says (Infinity was read as NaN and reported as "got nan")."""
    p = tmp_path / "inst.json"
    p.write_text(json.dumps(GOOD).replace('"eps_length": 5.0', f'"eps_length": {constant}'))
    with pytest.raises(InputError) as e:
        load_instance(p)
    assert e.value.field == field and needle in e.value.message, str(e.value)


@pytest.mark.parametrize("field,value", [
    ("fov", int("1" * 400)), ("eps_length", int("9" * 400)), ("fov", 10 ** 12 + 1),
])
def test_huge_numbers_name_the_field(field, value):
    with pytest.raises(InputError) as err:
        instance_from_dict(bad(**{field: value}))
    assert err.value.field == field
    assert len(str(err.value)) < 200  # one readable line, not the 400 digits


def test_numpy_scalars_are_accepted():
    d = bad(fov=np.int64(3), eps_length=np.float64(5.0))
    d["weights"] = [[np.float32(v) for v in row] for row in GOOD["weights"]]
    inst = instance_from_dict(d)
    assert inst.fov == 3 and inst.eps_length == 5.0 and inst.weights[1, 2] == pytest.approx(0.4)


def test_numpy_arrays_are_accepted():
    d = bad(weights=np.array(GOOD["weights"]), start=np.array([0, 0]), goal=(2, 1))
    inst = instance_from_dict(d)
    assert inst.weights.shape == (2, 3) and inst.start == (0, 0) and inst.goal == (2, 1)
    with pytest.raises(InputError, match="2-d"):
        instance_from_dict(bad(weights=np.ones(3)))


# --- geo ([contract, section 7][contract-7]) ----------------------------------------------------

GEO = {"crs": "EPSG:32633", "transform": [25.0, 0.0, 512000.0, 0.0, -25.0, 5153000.0]}


def test_geo_is_kept_written_and_survives_with_and_save(tmp_path):
    inst = instance_from_dict({**GOOD, "geo": GEO})
    assert inst.geo == GEO
    assert inst.to_dict()["geo"] == GEO
    assert inst.with_(moves=8).geo == GEO
    save_instance(inst, tmp_path / "i.json")
    assert json.loads((tmp_path / "i.json").read_text())["geo"] == GEO
    assert load_instance(tmp_path / "i.json").geo == GEO
    # without geo nothing is written, and a null geo is no geo
    assert "geo" not in instance_from_dict(GOOD).to_dict()
    assert instance_from_dict({**GOOD, "geo": None}).geo is None
    # integers and WKT are taken
    ints = instance_from_dict({**GOOD, "geo": {"crs": "EPSG:4326", "transform": [1, 0, 0, 0, -1, 0]}})
    assert ints.geo["transform"] == [1.0, 0.0, 0.0, 0.0, -1.0, 0.0]
    from pyproj import CRS
    long_crs = CRS.from_epsg(32633).to_wkt()
    assert instance_from_dict({**GOOD, "geo": {**GEO, "crs": long_crs}}).geo["crs"] == long_crs


@pytest.mark.parametrize("geo,field", [
    ("EPSG:32633", "geo"),
    ({"transform": GEO["transform"]}, "geo.crs"),
    ({"crs": "EPSG:32633"}, "geo.transform"),
    ({**GEO, "units": "m"}, "geo.units"),
    ({**GEO, "crs": "EPSG:999999"}, "geo.crs"),
    ({**GEO, "crs": "not a crs"}, "geo.crs"),
    ({**GEO, "crs": ""}, "geo.crs"),
    ({**GEO, "crs": 32633}, "geo.crs"),
    ({**GEO, "crs": "EPSG:4978"}, "geo.crs"),  # geocentric: no map
    ({**GEO, "transform": [25.0, 0.0, 512000.0, 0.0, -25.0]}, "geo.transform"),
    ({**GEO, "transform": "25,0,0,0,-25,0"}, "geo.transform"),
    ({**GEO, "transform": [25.0, 0.0, 512000.0, 0.0, float("nan"), 0.0]}, "geo.transform[4]"),
    ({**GEO, "transform": [25.0, 0.0, "x", 0.0, -25.0, 0.0]}, "geo.transform[2]"),
    ({**GEO, "transform": [25.0, 0.0, 512000.0, 0.0, 0.0, 5153000.0]}, "geo.transform"),
    ({**GEO, "transform": [1.0, 2.0, 0.0, 2.0, 4.0, 0.0]}, "geo.transform"),  # a e = b d
])
def test_bad_geo_names_the_field(geo, field):
    with pytest.raises(InputError) as e:
        instance_from_dict({**GOOD, "geo": geo})
    assert e.value.field == field
    assert "\n" not in str(e.value)


# --- no_fly ([contract, section 8][contract-8]) -------------------------------------------------

ZONED = {"name": "z", "weights": [[1.0] * 4] * 3, "start": [0, 0], "goal": [3, 0], "fov": 1,
         "eps_length": 3.0, "eps_smoothness": math.pi, "moves": 4}


def test_no_fly_is_kept_sorted_masked_written_and_survives_with_and_save(tmp_path):
    inst = instance_from_dict({**ZONED, "no_fly": [[2, 1], [1, 0], (2, 0), np.array([1, 1])]})
    assert inst.no_fly == ((1, 0), (1, 1), (2, 0), (2, 1))
    assert inst.blocked.tolist() == [[False, True, True, False], [False, True, True, False],
                                     [False] * 4]  # blocked[y, x]
    with pytest.raises(ValueError):
        inst.blocked[0, 0] = True
    assert inst.to_dict()["no_fly"] == [[1, 0], [1, 1], [2, 0], [2, 1]]
    assert inst.with_(moves=8).no_fly == inst.no_fly
    import pickle  # as a study sends it to its workers

    sent = pickle.loads(pickle.dumps(inst))
    assert sent.no_fly == inst.no_fly and np.array_equal(sent.blocked, inst.blocked)
    assert not sent.blocked.flags.writeable and sent.d_min == inst.d_min
    save_instance(inst, tmp_path / "z.json")
    back = load_instance(tmp_path / "z.json")
    assert back.no_fly == inst.no_fly and back.to_dict() == inst.to_dict()
    # without zones (absent, empty or null) nothing is written: the file of before
    for d in (ZONED, {**ZONED, "no_fly": []}, {**ZONED, "no_fly": None}):
        z = instance_from_dict(d)
        assert z.no_fly == () and not z.blocked.any() and "no_fly" not in z.to_dict()
    assert list(instance_from_dict(GOOD).to_dict()) == list(GOOD)


def test_budget_check_stays_the_free_distance_and_d_min_goes_around_the_zones():
    """[contract, section 8][contract-8]: eps_length 3 passes the check (the free distance),
    although the zones make every walk longer; d_min, the N_l base, is the walk around them."""
    inst = instance_from_dict({**ZONED, "no_fly": [[1, 0], [2, 0], [1, 1], [2, 1]]})
    assert inst.eps_length == 3.0
    assert inst.d_min == 7.0  # up to row 2, across, down
    assert inst.with_(moves=8).d_min == 7.0  # no diagonal may cut a zone's corner
    closed = instance_from_dict({**ZONED, "no_fly": [[1, 0], [1, 1], [1, 2]]})
    assert closed.d_min == math.inf  # valid: the zones leave no path, the methods say so
    assert instance_from_dict(ZONED).d_min == 3.0
    assert eps_length_for((0, 0), (3, 0), 4, 0.5, inst.blocked) == pytest.approx(10.5)
    assert eps_length_for((0, 0), (3, 0), 4, 0.5, instance_from_dict(ZONED).blocked) == 4.5


@pytest.mark.parametrize("no_fly,field,needle", [
    ("1,0", "no_fly", "list of cells"),
    ({"x": 1}, "no_fly", "list of cells"),
    ([[1, 0], [1]], "no_fly[1]", "pair"),
    ([[1, 0], 5], "no_fly[1]", "pair"),
    ([[0.5, 1]], "no_fly[0][0]", "integer"),
    ([[True, 1]], "no_fly[0][0]", "number"),
    ([[1, "2"]], "no_fly[0][1]", "number"),
    ([[1, 0], [4, 0]], "no_fly[1]", "outside"),
    ([[1, 0], [1, -1]], "no_fly[1]", "outside"),
    ([[1.0, 0.0], [4.0, 0.0]], "no_fly[1]", "outside"),
    ([[1, 0], [10 ** 30, 0]], "no_fly[1]", "outside"),
    ([[2, 2], [1, 0], [2, 2]], "no_fly[2]", "repeats no_fly[0]"),
    ([[2, 2], [1, 0], [1.0, 0]], "no_fly[2]", "repeats no_fly[1]"),
    ([[1, 1], [0, 0]], "start", "no_fly[1]"),
    ([[3, 0]], "goal", "no_fly[0]"),
])
def test_bad_no_fly_names_the_field(no_fly, field, needle):
    with pytest.raises(InputError) as e:
        instance_from_dict({**ZONED, "no_fly": no_fly})
    assert e.value.field == field
    assert needle in e.value.message and "\n" not in str(e.value)


def test_a_large_zone_is_checked_at_c_speed(monkeypatch):
    """Pairs of Python ints (what JSON gives) skip the cell-by-cell check, which names a bad cell."""
    import cbpp_opt.instance as instance_module

    d = {**ZONED, "weights": [[1.0] * 300] * 300, "goal": [299, 0], "eps_length": 299}
    cells = [[x, y] for y in range(1, 300) for x in range(300)]  # all but row 0
    calls = []
    point = instance_module._point
    monkeypatch.setattr(instance_module, "_point", lambda *a: calls.append(a[1]) or point(*a))
    inst = instance_from_dict({**d, "no_fly": cells})
    assert len(inst.no_fly) == 299 * 300 and inst.d_min == 299.0
    assert calls == ["start", "goal"]
    with pytest.raises(InputError) as e:
        instance_from_dict({**d, "no_fly": cells + [[5, 7]]})
    assert e.value.field == "no_fly[89700]"
    with pytest.raises(InputError) as e:
        instance_from_dict({**d, "no_fly": cells + [[5, 300]]})
    assert e.value.field == "no_fly[89700]"


def test_content_hash_without_zones_is_that_of_before_and_sees_the_zones():
    from pathlib import Path

    from cbpp_opt.study.store import content_hash

    data = Path(__file__).resolve().parent.parent / "data"
    paper = load_instance(data / "paper" / "paper-bf-11x11.json")
    lost = load_instance(data / "maps" / "lost-person.json")
    # the hashes of these files before no_fly existed (so every stored study keeps its run keys)
    assert content_hash(paper) == "b786340fc4d5cb96dec9c554b14462a3b6d5a895e526e4a47dbb7571a1c2226e"
    assert content_hash(lost) == "6026cdb89fe687e8591cf0265dfb9fe598df36ab1c9da6562132f609ba5433da"
    zoned = paper.with_(no_fly=[[5, 5], [6, 5]])
    assert content_hash(zoned) != content_hash(paper)
    assert content_hash(paper.with_(no_fly=[[6, 5], [5, 5]])) == content_hash(zoned)  # a set
    assert content_hash(paper.with_(no_fly=[[5, 5]])) != content_hash(zoned)
    assert content_hash(paper.with_(no_fly=[])) == content_hash(paper)


def test_with_new_weights_replaces_the_pattern_and_back():
    """with_(weights=...) on a pattern instance said "give exactly one of 'weights' and
    'pattern'": new weights replace the pattern, a new pattern the weights."""
    import numpy as np

    from cbpp_opt.instance import instance_from_dict

    pattern = {"kind": "squarel", "width": 6, "height": 5}
    inst = instance_from_dict({"name": "p", "pattern": pattern, "start": [0, 0], "goal": [5, 4],
                               "eps_length": 12, "eps_smoothness": 1.6})
    w = np.arange(30, dtype=float).reshape(5, 6) / 30
    mine = inst.with_(weights=w)
    assert mine.pattern is None and np.array_equal(mine.weights, w)
    back = mine.with_(pattern=pattern)
    assert back.pattern is not None and np.array_equal(back.weights, inst.weights)
    assert inst.with_(moves=8).pattern == inst.pattern  # other changes keep the pattern


def test_a_name_may_have_any_space_or_script():
    """Only control characters are refused in a name (``str.isprintable`` refused a no-break
    space): the name is kept as it is."""
    name = "lost\u00a0person \u00e9t\u00e9 \u822a\u7ebf"
    assert instance_from_dict({**bad(), "name": name}).name == name
