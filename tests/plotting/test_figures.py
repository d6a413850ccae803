"""Figures: what each one draws, in which units, and where its legend and text sit."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg


class _Run:
    """The part of a SimResult the plots read: ``t``, signals by name, their units."""

    def __init__(self, t, units, **signals):
        self.t = np.asarray(t, dtype=float)
        self.units = dict(units)
        self._s = {k: np.asarray(v, dtype=float) for k, v in signals.items()}

    def __getitem__(self, name):
        return self._s[name]


_UNITS = {
    "theta": "rad",
    "theta_dot": "rad/s",
    "x": "m",
    "x_dot": "m/s",
    "F": "N",
    "x_ref": "m",
    "theta_ref": "rad",
    "x_ref_dot": "m/s",
    "theta_ref_dot": "rad/s",
}


@pytest.fixture(scope="module")
def tracked():
    t = np.linspace(0.0, 20.0, 2001)
    x_ref = 0.25 * np.tanh(1.5 * (t - 5.0)) + 0.25
    theta_ref = -0.03 * np.exp(-((t - 5.0) ** 2))
    return _Run(
        t,
        _UNITS,
        x=x_ref + 5e-5 * np.sin(t),
        x_ref=x_ref,
        theta=theta_ref + 1e-3 * np.sin(3 * t),
        theta_ref=theta_ref,
        F=0.4 * np.exp(-((t - 4.6) ** 2)),
    )


def _drawn(fig):
    FigureCanvasAgg(fig).draw()
    return fig.canvas.get_renderer()


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


# ----------------------------------------------------------------------------- labels and units
def test_axis_label_says_the_conversion_and_rejects_unknown_units():
    from gantrylab.plotting import axis_label, shown

    assert axis_label("theta", "rad") == r"$\theta$ [rad]"
    assert axis_label("theta", "rad", units={"theta": "deg"}) == r"$\theta$ [°]"
    assert axis_label("pos", "m", labels={"pos": "trolley"}) == "trolley [m]"
    np.testing.assert_allclose(shown([0.5], "theta", "rad", {"theta": "deg"}), [math.degrees(0.5)], rtol=1e-15)
    with pytest.raises(ValueError, match="unit = 'furlong' for data in 'm' is unknown"):
        axis_label("x", "m", units={"x": "furlong"})


def test_tracking_plot_has_error_and_force_axes(tracked):
    from gantrylab.plotting.control import tracking_plot

    fig = tracking_plot(tracked, [("x", "x_ref")], "t", errors=[("x", "x_ref")], signals=["F"], error_units={"x": "mm"})
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["$x$ [m]", "$x$ $-$ $x^*$ [mm]", "$F$ [N]"]
    err = axes[1].get_lines()[0].get_ydata()
    np.testing.assert_allclose(err, (tracked["x"] - tracked["x_ref"]) * 1e3, rtol=1e-13)
    lo, hi = axes[1].get_ylim()
    assert hi - lo < 0.2  # the 0.05 mm error fills its own axis (in mm)
    np.testing.assert_array_equal(axes[2].get_lines()[0].get_ydata(), tracked["F"])


def test_sway_is_drawn_in_the_degrees_its_axis_says(tracked):
    from gantrylab.plotting import response_plot
    from gantrylab.plotting.control import tracking_plot

    fig = tracking_plot(tracked, [("theta", "theta_ref")], errors=[("theta", "theta_ref")], units={"theta": "deg"})
    ax = fig.axes[0]
    assert ax.get_ylabel() == r"$\theta$ [°]"
    crane, ref = ax.get_lines()[:2]
    np.testing.assert_allclose(crane.get_ydata(), np.degrees(tracked["theta"]), rtol=1e-14)
    np.testing.assert_allclose(ref.get_ydata(), np.degrees(tracked["theta_ref"]), rtol=1e-14)
    assert "[°]" in fig.axes[1].get_ylabel()
    plain = response_plot(tracked, "theta")
    assert plain.axes[0].get_ylabel() == r"$\theta$ [rad]"
    np.testing.assert_array_equal(plain.axes[0].get_lines()[0].get_ydata(), tracked["theta"])


def test_a_force_limit_far_off_the_data_is_named_not_drawn(tracked):
    from gantrylab.plotting import LIMIT_STYLE
    from gantrylab.plotting.control import tracking_plot

    far = tracking_plot(tracked, [("x", "x_ref")], signals=["F"], limits={"F": 2.0}).axes[1]
    assert len(far.get_lines()) == 2  # F and the zero line
    assert any("limit ±2 N: off this scale" in t.get_text() for t in far.texts)
    near = tracking_plot(tracked, [("x", "x_ref")], signals=["F"], limits={"F": 0.5}).axes[1]
    limits = [ln for ln in near.get_lines() if ln.get_color() == LIMIT_STYLE["color"]]
    assert sorted(float(ln.get_ydata()[0]) for ln in limits) == [-0.5, 0.5]


# ----------------------------------------------------------------------------- control figures
def _report(physical, name="paper"):
    ev = np.asarray(physical, dtype=complex)
    top = float(ev.real.max())
    return SimpleNamespace(physical=ev, structural=np.array([0j]), gains_name=name, max_real_part=top, stable=top < 0)


@pytest.mark.parametrize(
    "physical",
    [
        [-25.1, -2.85 + 0.917j, -2.85 - 0.917j, 0.0544 + 0.829j, 0.0544 - 0.829j],
        [-46.0, -26.2 + 27.5j, -26.2 - 27.5j, -2.12, -0.235],
    ],
)
def test_eigenvalues_on_linear_axes_and_off_the_spines(physical):
    from gantrylab.plotting.control import eigenvalue_plot

    fig = eigenvalue_plot([_report(physical)])
    slowest = max(physical, key=lambda z: complex(z).real)
    for ax in fig.axes:
        assert ax.get_xscale() == "linear" and ax.get_yscale() == "linear"
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        for line in ax.get_lines():
            if line.get_marker() in ("None", "", None):
                continue
            for x, y in zip(line.get_xdata(), line.get_ydata()):
                assert x0 + 0.03 * (x1 - x0) < x < x1 - 0.03 * (x1 - x0), (ax.get_title(), x)
                assert y0 + 0.03 * (y1 - y0) < y < y1 - 0.03 * (y1 - y0), (ax.get_title(), y)
    zoom = fig.axes[1]
    assert any(f"{complex(slowest).real:+.3g}" in t.get_text() for t in zoom.texts)


def test_block_diagram_minus_where_each_feedback_enters():
    from gantrylab.plotting.control import block_diagram_plot

    ax = block_diagram_plot().axes[0]
    minus = sorted((t.get_position() for t in ax.texts if t.get_text() == "−"), key=lambda p: -p[1])
    assert len(minus) == 2
    (xu, yu), (xl, yl) = minus
    assert abs(xu - 3.0) < 0.2 and yu > 3.5 + 0.18  # upper junction: the x feedback comes from the top
    assert abs(xl - 3.0) < 0.2 and yl < 1.9 - 0.18  # lower junction: the theta feedback comes from below


# ----------------------------------------------------------------------------- legends and text placement
def test_energy_contour_legend_is_off_the_data(free_model):
    from gantrylab.model.energy import potential_surface
    from gantrylab.plotting import energy_contour_plot

    fig = energy_contour_plot(potential_surface(free_model), mark=(0.0, 0.0625))
    r = _drawn(fig)
    (legend,) = fig.legends
    assert not _overlaps(legend.get_window_extent(r), fig.axes[0].get_window_extent(r))
    assert "initial condition" in " ".join(t.get_text() for t in legend.get_texts())


def test_animation_clock_and_legend_are_off_the_crane(paper):
    from gantrylab.plotting.animation import CraneMotion, _Scene

    t = np.linspace(0.0, 4.0, 81)
    motion = CraneMotion(t, 0.05 * np.sin(3 * t), 0.1 * t, 0.1 * t)
    scene = _Scene(paper, motion, "test", (7.0, 4.6), 1.0)
    scene.draw(40)
    r = _drawn(scene.fig)
    crane = scene.ref.axes
    box = crane.get_window_extent(r)
    assert scene.clock.axes is not crane and not _overlaps(scene.clock.get_window_extent(r), box)
    assert "x* = " in scene.clock.get_text()
    assert not _overlaps(crane.get_legend().get_window_extent(r), box)


def test_mode_shapes_carry_the_units_of_mass_normalised_shapes(paper):
    from gantrylab.model.modes import normal_modes
    from gantrylab.plotting.modes import mode_shapes_plot

    modes = normal_modes(paper)
    fig = mode_shapes_plot(modes, paper)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert len(texts) == 2
    for k, text in enumerate(texts):
        assert f"{modes.A[0, k]:.4g} kg$^{{-1/2}}$ m$^{{-1}}$" in text
        assert f"{modes.A[1, k]:.4g} kg$^{{-1/2}}$" in text
        assert " rad," not in text and f"{modes.A[1, k]:.4g} m" not in text
        assert f"{modes.A[1, k] / modes.A[0, k]:+.5f} m/rad" in text


def test_crosscheck_energy_of_the_forced_crane_has_no_spring(paper, tmp_path, monkeypatch):
    from gantrylab.app.jobs.crosscheck import run_crosscheck
    from gantrylab.plotting import crosscheck as xplot

    zeros, titles = {}, {}
    original = xplot.crosscheck_energy_plot

    def spy(run, *args, **kwargs):
        fig = original(run, *args, **kwargs)
        zeros[run.name] = kwargs.get("energy_zero")
        titles[run.name] = fig.get_suptitle()
        return fig

    monkeypatch.setattr(xplot, "crosscheck_energy_plot", spy)
    run_crosscheck(paper, tmp_path, run="open-loop", t_end=2.5)
    assert "no spring" in zeros["open-loop"] and "spring at rest" not in titles["open-loop"]
    from gantrylab.studies.crosscheck import crosscheck

    # the overlay's legend sits below the axes
    fig = xplot.crosscheck_overlay_plot(crosscheck(paper, "open-loop", t_end=2.5, half_step=False))
    r = _drawn(fig)
    (legend,) = fig.legends
    assert all(not _overlaps(legend.get_window_extent(r), ax.get_window_extent(r)) for ax in fig.axes)


def test_open_loop_note_gives_the_friction_units(paper, tmp_path):
    from gantrylab.app.jobs.paper import run_open_loop
    from gantrylab.params import FIELDS

    _, text = run_open_loop(paper, tmp_path, t_end=3.0)
    b1, b2 = (FIELDS[k].unit.replace("*", "·") for k in ("b1", "b2"))
    assert f"b1 = {paper.b1:g} {b1}" in text and f"b2 = {paper.b2:g} {b2}" in text


# ----------------------------------------------------------------------------- the report's tables
def test_report_tables_never_break_numbers_or_words(tmp_path):
    from gantrylab.app.report.document import _CSS, _breakable, _Doc

    doc = _Doc(tmp_path)
    doc.table(
        ["a", "b", "c"],
        [["1.60", 0.111279, "Lagrangian"], ["+8.20 %", "not arrived", "m1*x**2 + 1e-06*y"]],
        col_classes={2: "expr"},
    )
    page = doc.h[-1]
    for num in ("1.60", "0.111279", "+8.20 %"):
        assert f'<td class="num">{num}</td>' in page
    assert "<td>not arrived</td>" in page
    assert "anywhere" not in _CSS and "break-all" not in _CSS
    num_rule = _CSS[_CSS.index("td.num{") :].split("}", 1)[0]
    assert "white-space:nowrap" in num_rule
    broken = _breakable("m1*(l**2*theta_dot**2 + 1e-06*x) - 2.5e+03/4")
    assert "<wbr>" in broken
    pieces = broken.split("<wbr>")
    assert "".join(pieces) == "m1*(l**2*theta_dot**2 + 1e-06*x) - 2.5e+03/4"
    for a, b in itertools.pairwise(pieces):  # never between two digits, nor inside a name
        assert not (a[-1:].isalnum() and b[:1].isalnum())
