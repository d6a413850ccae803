import dataclasses
import math
import re
from pathlib import Path

import pytest

import gantrylab
from gantrylab import ConfigFileError, CraneParams, ParameterError, load_params
from gantrylab.params import FIELDS, PRESETS, apply_overrides, parse_override


def test_paper_preset_is_table_1(paper):
    assert paper.as_dict() == {
        "M": 0.548069759,
        "m1": 0.088338025,
        "m2": 0.022245336,
        "l": 0.2,
        "r": 0.02,
        "g": 9.81,
        "K": 100.0,
        "b1": 0.1,
        "b2": 0.5,
    }


def test_light_preset_is_the_paper_crane_with_a_frictionless_pivot(paper):
    light = CraneParams.preset("light")
    assert light.b1 == 0.0
    assert {k for k, v in light.as_dict().items() if v != paper.as_dict()[k]} == {"b1"}


def test_every_preset_the_package_names_exists():
    pattern = re.compile(r"""(?:\bCraneParams\.|(?<![\w.]))preset\(\s*["'](\w+)["']|\bPRESETS\[\s*["'](\w+)["']""")
    named = {
        a or b
        for p in Path(gantrylab.__file__).parent.rglob("*.py")
        for a, b in pattern.findall(p.read_text(encoding="utf-8"))
    }
    assert {"paper", "light"} <= named <= set(PRESETS), sorted(named - set(PRESETS))


def test_frozen(paper):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.l = 0.3


def test_replace_validates(paper):
    assert paper.replace(l=0.3).l == 0.3
    assert paper.l == 0.2
    with pytest.raises(
        ParameterError,
        match=r"^l \(pendulum length.*\) = -0.3 is out of range; "
        r"allowed: a finite number in \[0.001, 1000\] \(no crane's",
    ):
        paper.replace(l=-0.3)


@pytest.mark.parametrize(
    "name,value,fragment",
    [
        ("M", -1.0, "M (cart mass [kg]) = -1.0 is out of range; allowed: a finite number in [1e-6, 1e8] (a milligram"),
        ("m1", 0.0, "m1 (sphere (payload) mass [kg]) = 0.0 is out of range; allowed: a finite number in [1e-6, 1e8]"),
        ("m2", -0.1, "m2 (rod mass [kg]) = -0.1 is out of range; allowed: a finite number in [0, 1e8]"),
        ("K", math.nan, "K (spring stiffness [N/m]) = nan is not finite"),
        ("g", math.inf, "g (gravitational acceleration [m/s^2]) = inf is not finite"),
        ("b1", "a", "b1 (viscous friction at the pivot [N*m*s/rad]) = 'a' is not a number"),
    ],
)
def test_bad_values_name_field_value_range(paper, name, value, fragment):
    with pytest.raises(ParameterError) as exc:
        paper.replace(**{name: value})
    assert fragment in str(exc.value)
    assert "\n" not in str(exc.value)


def test_r_must_be_below_l(paper):
    with pytest.raises(
        ParameterError, match=r"r \(sphere radius \[m\]\) = 0.2 is out of range; allowed: 0 <= r < l = 0.2"
    ):
        paper.replace(r=0.2)


def test_unknown_name(paper):
    with pytest.raises(ParameterError, match="unknown parameter 'mass'"):
        paper.replace(mass=1.0)


def test_unknown_preset():
    with pytest.raises(ParameterError, match="unknown preset 'nope'; known: paper"):
        CraneParams.preset("nope")


def test_overrides(paper):
    p = apply_overrides(paper, ["l=0.3", "K=50"])
    assert (p.l, p.K) == (0.3, 50.0)
    assert parse_override(" l = 0.25 ") == ("l", 0.25)
    for bad, msg in [
        ("l", "not of the form name=value"),
        ("zz=1", "unknown parameter 'zz'"),
        ("l=abc", "l (pendulum length, pivot to sphere centre [m]) = 'abc' is not a number"),
    ]:
        with pytest.raises(ParameterError, match=re.escape(msg)):
            parse_override(bad)


def test_toml_with_preset(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('preset = "paper"\nl = 0.3\nK = 50\n')
    p = load_params(f)
    assert (p.l, p.K, p.M) == (0.3, 50.0, PRESETS["paper"]["M"])


def test_toml_full_and_table(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[crane]\n" + "\n".join(f"{k} = {v!r}" for k, v in PRESETS["paper"].items()))
    assert load_params(f) == CraneParams.preset("paper")


def test_toml_missing_field(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("M = 1.0\n")
    with pytest.raises(ParameterError, match="missing parameter 'm1'"):
        load_params(f)


def test_toml_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("l = = 3\n")
    with pytest.raises(ConfigFileError, match="is not valid TOML"):
        load_params(bad)
    with pytest.raises(ConfigFileError, match="does not exist"):
        load_params(tmp_path / "missing.toml")
    nan = tmp_path / "nan.toml"
    nan.write_text('preset = "paper"\nM = nan\n')
    with pytest.raises(ParameterError, match="M .* = nan is not finite"):
        load_params(nan)
    unk = tmp_path / "unk.toml"
    unk.write_text('preset = "paper"\nmass = 1\n')
    with pytest.raises(ParameterError, match="unknown parameter 'mass'"):
        load_params(unk)


def test_fields_documented():
    doc = CraneParams.__doc__
    for name, info in FIELDS.items():
        assert f"{name} : float" in doc
        assert info.unit
