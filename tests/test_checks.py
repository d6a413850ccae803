"""The shared validators (gantrylab._checks): the house message, bools, numpy scalars, NaN, inf, huge integers."""

import argparse
import math
import re
from fractions import Fraction

import numpy as np
import pytest

from gantrylab import CraneParams, _checks
from gantrylab.control.path import TanhPath
from gantrylab.control.pid import PID
from gantrylab.errors import ConfigFileError, OptionError, ParameterError

BIG = 10**400


@pytest.mark.parametrize(
    "value",
    [
        True,
        False,
        np.True_,
        "1",
        None,
        1j,
        [1.0],
        math.nan,
        math.inf,
        -math.inf,
        BIG,
        -BIG,
        0,
        -1.0,
        np.float64(-1.0),
        np.int64(0),
    ],
)
def test_positive_refuses_everything_but_a_finite_number_above_zero(value):
    with pytest.raises(OptionError, match=r"^rtol = .+ is invalid; allowed: a finite number > 0$"):
        _checks.positive("rtol", value)


@pytest.mark.parametrize("value", [1, 2.5, np.float32(0.5), np.float64(1e-9), np.int64(3), Fraction(1, 2), 10**300])
def test_positive_accepts_numbers_and_numpy_scalars_as_floats(value):
    v = _checks.positive("rtol", value)
    assert type(v) is float and v == float(value)


@pytest.mark.parametrize(
    "value,shown",
    [
        (-1, "-1"),
        (-1.0, "-1.0"),
        (np.float64(-1.5), "-1.5"),
        (np.int64(-2), "-2"),
        ("a", "'a'"),
        (BIG, "10000...00000 (401 digits)"),
        (-BIG, "-10000...00000 (401 digits)"),
        pytest.param(10**5000, "an integer of more than", id="5001-digits"),
    ],
)
def test_the_message_shows_the_value_as_given(value, shown):
    with pytest.raises(ParameterError) as info:
        _checks.positive("kp", value, error=ParameterError)
    assert str(info.value).startswith(f"kp = {shown}") and "\n" not in str(info.value)


def test_the_words_say_what_is_wrong():
    cases = [("a", "is not a number"), (math.nan, "is not finite"), (BIG, "is not finite"), (-1.0, "is out of range")]
    for value, verdict in cases:
        with pytest.raises(OptionError, match=f"^M = .* {verdict}; allowed: a finite number > 0$"):
            _checks.positive("M", value, words=_checks.DETAILED)
    for value, verdict in [("a", "is invalid"), (math.inf, "is invalid"), (0.0, "is out of range")]:
        with pytest.raises(OptionError, match=f" {verdict}; "):
            _checks.positive("R", value, words=_checks.RANGE)


@pytest.mark.parametrize(
    "kwargs,text",
    [
        ({}, "a finite number"),
        ({"low": 0.0, "low_open": False}, "a finite number >= 0"),
        ({"high": 1.0}, "a finite number < 1"),
        ({"low": 0.0, "high": 0.1, "high_open": False, "unit": "s"}, "a finite number in (0, 0.1] [s]"),
        ({"nonzero": True, "unit": "m"}, "a finite number != 0 [m]"),
        ({"low": 0.0, "finite": False}, "a number > 0"),
    ],
)
def test_ranges_in_words(kwargs, text):
    assert _checks.allowed_text(**kwargs) == text


def test_range_ends_and_none():
    assert _checks.number("t_end", 1000, 0.0, 1000.0, high_open=False) == 1000.0
    for bad in (0, 1000.5):
        with pytest.raises(OptionError, match=r"allowed: a finite number in \(0, 1000\]$"):
            _checks.number("t_end", bad, 0.0, 1000.0, high_open=False)
    assert _checks.positive("Ts", None, none=True) is None
    with pytest.raises(OptionError, match=r"^Ts = -1 is invalid; allowed: a finite number > 0 \[s\] or None$"):
        _checks.positive("Ts", -1, unit="s", none=True)
    with pytest.raises(OptionError, match=r"^--light-b1 -1.0 is invalid; allowed: a finite number >= 0$"):
        _checks.nonnegative("--light-b1", -1.0)
    assert _checks.number("limit", math.inf, 0.0, finite=False) == math.inf
    with pytest.raises(OptionError, match="nan is invalid"):
        _checks.number("limit", math.nan, 0.0, finite=False)


def test_number_typed_as_text():
    assert _checks.number_text(None, "0.5", 0.0) == 0.5
    for text in ("-1", "abc", "1_0", "inf", "nan"):
        with pytest.raises(argparse.ArgumentTypeError, match=f"^'{text}' is invalid; allowed: a finite number > 0$"):
            _checks.number_text(None, text, 0.0, error=argparse.ArgumentTypeError)


def test_integer():
    assert _checks.integer("n", np.int64(3), 1) == 3 and type(_checks.integer("n", np.int64(3), 1)) is int
    for bad in (0, 2.0, True, np.True_, "3", None, 11):
        with pytest.raises(ConfigFileError, match=r"^runs = .+ is invalid; allowed: an integer >= 1 and <= 10$"):
            _checks.integer("runs", bad, 1, 10, error=ConfigFileError)
    assert _checks.integer("threads", None, 1, none=True) is None
    with pytest.raises(OptionError, match=r"^--workers 0 is invalid; allowed: an integer >= 1$"):
        _checks.integer("--workers", 0, 1)


def test_choice():
    assert _checks.choice("config", "full", ("forced", "full")) == "full"
    with pytest.raises(OptionError, match=r"^config = 'free' is unknown; allowed: forced, full$"):
        _checks.choice("config", "free", ("forced", "full"))
    with pytest.raises(OptionError, match=r"^run = \[1\] is unknown; allowed: free, all$"):
        _checks.choice("run", [1], {"free": 1}, allowed="free, all")


def test_pair_and_time_span():
    assert _checks.time_span((0, np.float64(2.5))) == (0.0, 2.5)
    for bad, what in [
        ((0, 1, 2), "two numbers (start, end)"),
        (5, "two numbers (start, end)"),
        ((1, 0), "finite start < end"),
        ((0, math.inf), "finite start < end"),
        ((0, BIG), "finite start < end"),
        ((0, math.nan), "finite start < end"),
    ]:
        with pytest.raises(OptionError, match=rf"^t_span = .* is invalid; allowed: {re.escape(what)}$") as info:
            _checks.time_span(bad)
        assert len(str(info.value)) < 120
    assert _checks.pair("limits", (-math.inf, 2), finite=False) == (-math.inf, 2.0)
    with pytest.raises(OptionError, match=r"allowed: low < high$"):
        _checks.pair("limits", (2, 2), finite=False)


def test_whole_steps():
    assert _checks.whole_steps(1.0, 0.01) == 100
    assert _checks.whole_steps(10.0, 1e-3) == 10_000
    assert _checks.whole_steps(1.0, 0.03) is None
    assert _checks.whole_steps(0.004, 0.01) is None  # less than one step
    assert _checks.whole_steps(1.0, 5e-324) is None  # no finite count
    assert _checks.whole_steps(1.0 + 1e-7, 0.5) is None and _checks.whole_steps(1.0 + 1e-7, 0.5, tol=1e-6) == 2


def test_output_and_sampled_grids():
    t = _checks.output_grid(0.0, 1.05, 0.1, max_samples=100)
    assert t.size == 12 and t[-1] == 1.05 and t[10] == pytest.approx(1.0)
    with pytest.raises(OptionError, match=r"^t_span / dt = 1e\+03 output samples; allowed: at most 1e\+02"):
        _checks.output_grid(0.0, 1.0, 1e-3, max_samples=100)
    grid = _checks.output_grid(0.0, 1.0, 0.04, max_samples=100)
    Ts, n, k = _checks.sampled_grid(0.0, 1.0, 0.02, grid, max_samples=100)
    assert (Ts, n) == (0.02, 50) and k.tolist() == list(range(0, 51, 2))
    with pytest.raises(OptionError, match=r"^dt = 0.01 s: output times must be whole multiples of Ts = 0.02 s"):
        _checks.sampled_grid(
            0.0, 1.0, 0.02, _checks.output_grid(0.0, 1.0, 0.01, max_samples=100), max_samples=100, dt=0.01
        )
    with pytest.raises(OptionError, match=r"^t_span length 1 s is not a whole number of samples Ts = 0.03 s$"):
        _checks.sampled_grid(0.0, 1.0, 0.03, grid, max_samples=100)
    with pytest.raises(OptionError, match=r"^Ts = 0 is invalid; allowed: a finite number > 0 \[s\]$"):
        _checks.sampled_grid(0.0, 1.0, 0, grid, max_samples=100)
    with pytest.raises(OptionError, match=r"^t_span / Ts = 1e\+03 samples; allowed: at most 1e\+02$"):
        _checks.sampled_grid(0.0, 1.0, 1e-3, grid, max_samples=100)


def test_bounds_hold_one_rule_for_floats_and_arrays():
    b = _checks.Bounds(0.0, 1.0, low_open=False)
    values = [-1.0, 0.0, 0.5, 1.0, math.nan, math.inf]
    assert (
        b.admits(np.array(values)).tolist()
        == [bool(b.admits(v)) for v in values]
        == [False, True, True, False, False, False]
    )
    assert b.text == "a finite number in [0, 1)"
    assert b.check("x", 0.5) == 0.5
    with pytest.raises(OptionError, match=r"^x = 1.0 is invalid; allowed: a finite number in \[0, 1\)$"):
        b.check("x", 1.0)


@pytest.mark.parametrize(
    "make,error,start",
    [
        (lambda: PID(kp=BIG), OptionError, "kp = 10000...00000 (401 digits) is invalid"),
        (lambda: PID(kp=1.0, Tf=BIG), OptionError, "Tf = 10000...00000 (401 digits) is invalid"),
        (lambda: PID(kp=1.0, limits=(BIG, 0)), OptionError, "limits = (10000...00000 (401 digits), 0) is invalid"),
        (lambda: TanhPath(d=BIG), OptionError, "path option d [m] = 10000...00000 (401 digits) is invalid"),
        (
            lambda: CraneParams.preset("paper").replace(l=BIG),
            ParameterError,
            "l (pendulum length, pivot to sphere centre [m]) = 10000...00000 (401 digits) is not finite",
        ),
    ],
)
def test_a_huge_integer_gives_the_one_line_error(make, error, start):
    with pytest.raises(error) as info:
        make()
    assert str(info.value).startswith(start) and "\n" not in str(info.value)


def test_toml_file(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('preset = "paper"\n[x]\nkp = 1\n', encoding="utf-8")
    assert _checks.toml_file(good, "gains") == {"preset": "paper", "x": {"kp": 1}}
    bad = tmp_path / "bad.toml"
    bad.write_text("l = = 3\n")
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"title = '\xe9'\n")
    for path, what in [
        (tmp_path / "none.toml", "does not exist"),
        (tmp_path, "is a directory"),
        (bad, "is not valid TOML: "),
        (latin, "cannot be read: "),
    ]:
        with pytest.raises(ConfigFileError, match=f"^parameter file {re.escape(repr(str(path)))} {what}") as info:
            _checks.toml_file(path, "parameter")
        assert "\n" not in str(info.value)
