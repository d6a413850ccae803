"""The realistic loop's switches of the page *Closed loop*: drive, sampling, sensors, wind.

Off by default: with the three switches off the run is the ideal loop of
``gantrylab simulate closed-loop``.  With any one on, the two-PID law runs
through :func:`gantrylab.sim.loop.run_loop` as a campaign's realistic run does
(:mod:`gantrylab.studies.campaign.realistic`): the law sampled at the set-up's
``Ts`` (empty: the realistic loop's :data:`~gantrylab.studies.campaign.realistic.CONTROL_PERIOD`)
in its own sampled form, with

- **drive** ``actuator``: a :class:`~gantrylab.sim.drives.ForceActuator` of lag ``lag``
  and slew rate ``slew`` (the law's own limit saturates the command);
- **sensors** ``encoders``: the realistic loop's sensors
  (:meth:`~gantrylab.studies.campaign.realistic.RealisticLoop.sensors`): encoders of
  ``x_counts`` and ``theta_counts``, the sway's noise ``theta_noise``, the speeds as
  backward differences, seeded by ``sensor_seed``, each reading ``latency`` samples late;
- **wind** ``on``: the realistic loop's wind
  (:meth:`~gantrylab.studies.campaign.realistic.RealisticLoop.wind`) whose mean alone
  holds the load at the angle ``wind_sway`` with the cart held, gusts of intensity
  ``gusts`` (sigma over the mean speed), seeded by ``wind_seed``.

The defaults are the realistic loop's sizing for the preset crane and the CLI's
default distance (:func:`~gantrylab.studies.campaign.realistic.realistic_loop`).
A speed drive takes a speed command, which the two-PID law (a force law) does not give:
the page offers the force drives only.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

from gantrylab import _checks
from gantrylab.errors import GantrylabError

__all__ = ["DRIVES", "SENSORS", "WINDS", "Realistic", "field_rows", "defaults", "parse", "run"]

#: The drive switch: ideal (the force as commanded) or a lagging, slew-limited actuator.
DRIVES = ("ideal", "actuator")
#: The sensor switch: the true state, or the realistic loop's encoders.
SENSORS = ("perfect", "encoders")
#: The wind switch.
WINDS = ("off", "on")
#: The largest sensor latency [samples] and seed the page takes.
MAX_LATENCY = 100
MAX_SEED = 2**32 - 1


def field_rows() -> list[tuple[str, str, str, tuple[str, ...]]]:
    """The fields: (name, label, unit, choices), in the order the page shows them."""
    return [
        ("drive", "drive (ideal: the force as commanded)", "", DRIVES),
        ("lag", "drive lag τ", "s", ()),
        ("slew", "drive slew rate (empty: none)", "N/s", ()),
        ("sensors", "sensors (perfect: the true state)", "", SENSORS),
        ("x_counts", "cart encoder counts", "1/m", ()),
        ("theta_counts", "sway encoder counts", "1/rad", ()),
        ("theta_noise", "sway sensor noise σ", "rad", ()),
        ("latency", "sensor latency", "samples", ()),
        ("sensor_seed", "sensor noise seed", "", ()),
        ("wind", "wind on the load", "", WINDS),
        ("wind_sway", "static sway of the mean wind", "rad", ()),
        ("gusts", "gust intensity σ/V̄", "", ()),
        ("wind_seed", "gust seed", "", ()),
    ]


#: The fields without a slider (a seed, a count of samples, an optional rate).
NO_SLIDER = ("slew", "latency", "sensor_seed", "wind_seed")


def _text(v: float) -> str:
    """A sizing as a field shows it: four significant digits."""
    return repr(float(f"{float(v):.4g}"))


@functools.lru_cache(maxsize=8)
def defaults(crane: str = "paper") -> dict[str, str]:
    """The switches off, the other fields the realistic loop's sizing for the preset crane (module notes)."""
    from gantrylab.app.options import OPTION_DEFAULTS
    from gantrylab.control.task import task_for
    from gantrylab.params import preset
    from gantrylab.studies.campaign.realistic import realistic_loop

    params = preset(crane)
    loop = realistic_loop(params, task_for(params, OPTION_DEFAULTS["--distance"]))
    return {
        "drive": "ideal",
        "lag": _text(loop.drive.time_constant),
        "slew": _text(loop.drive.slew_rate),
        "sensors": "perfect",
        "x_counts": _text(loop.x_counts),
        "theta_counts": _text(loop.theta_counts),
        "theta_noise": _text(loop.theta_noise),
        "latency": "0",
        "sensor_seed": "0",
        "wind": "off",
        "wind_sway": _text(loop.theta_band / 2),
        "gusts": "0.15",
        "wind_seed": "1",
    }


@dataclass(frozen=True)
class Realistic:
    """The checked switches and values of a set-up (``None`` for a part switched off)."""

    drive: tuple[float, float | None] | None  # (lag [s], slew [N/s] or None)
    sensors: tuple[float, float, float, int, int] | None  # (x counts, theta counts, noise, latency, seed)
    wind: tuple[float, float, int] | None  # (static sway [rad], gust intensity, seed)

    @property
    def on(self) -> bool:
        """Whether any part is switched on (else the run is the ideal loop)."""
        return any(p is not None for p in (self.drive, self.sensors, self.wind))


def _integer(name: str, text: str, high: int) -> int:
    try:
        value: object = int(text)
    except ValueError:
        value = text
    return _checks.integer(name, value, 0, high)


def parse(setup: Mapping[str, str]) -> Realistic:
    """The realistic loop of a normalised set-up; every refused field with its one-line message.

    Raises
    ------
    SetupError
        Each field that is refused: a switch not among its choices, a number out of its range.
    """
    from gantrylab.app.web.setup import SetupError

    errors: dict[str, str] = {}

    def check(name, fn):
        try:
            return fn()
        except GantrylabError as exc:
            errors[name] = str(exc)
            return None

    for name, _label, _unit, choices in field_rows():
        if choices and setup[name] not in choices:
            errors[name] = f"{name} {setup[name]!r} is unknown; allowed: {', '.join(choices)}"
    pos = functools.partial(_checks.number_text, low=0.0, words=_checks.RANGE)
    lag = check("lag", lambda: _checks.number_text("lag", setup["lag"], 0.0, low_open=False, unit="s"))
    slew = None if setup["slew"] == "" else check("slew", lambda: pos("slew", setup["slew"], unit="N/s"))
    xc = check("x_counts", lambda: pos("x_counts", setup["x_counts"], unit="1/m"))
    tc = check("theta_counts", lambda: pos("theta_counts", setup["theta_counts"], unit="1/rad"))
    noise = check("theta_noise", lambda: _checks.number_text("theta_noise", setup["theta_noise"], 0.0, low_open=False))
    latency = check("latency", lambda: _integer("latency", setup["latency"], MAX_LATENCY))
    sseed = check("sensor_seed", lambda: _integer("sensor_seed", setup["sensor_seed"], MAX_SEED))
    sway = check(
        "wind_sway",
        lambda: _checks.number_text(
            "wind_sway",
            setup["wind_sway"],
            -math.pi / 4,
            math.pi / 4,
            nonzero=True,
            unit="rad",
            allowed="0 < |wind_sway| < 0.785 rad (pi/4)",
        ),  # fmt: skip
    )
    gusts = check(
        "gusts", lambda: _checks.number_text("gusts", setup["gusts"], 0.0, 1.0, low_open=False, high_open=False)
    )
    wseed = check("wind_seed", lambda: _integer("wind_seed", setup["wind_seed"], MAX_SEED))
    if errors:
        raise SetupError(errors)
    return Realistic(
        drive=(lag, slew) if setup["drive"] == "actuator" else None,
        sensors=(xc, tc, noise, latency, sseed) if setup["sensors"] == "encoders" else None,
        wind=(sway, gusts, wseed) if setup["wind"] == "on" else None,
    )


def run(prep, gains, real: Realistic, t_end: float):
    """The two-PID law with ``gains`` through the realistic loop of ``real`` (module notes); its SimResult.

    Parameters
    ----------
    prep : Prepared
        The set-up (crane, path, start).
    gains : PIDGains
        The law's gains; sampled at their ``Ts``, else at the realistic loop's period.
    real : Realistic
        The switches (at least one on).
    t_end : float
        The run's end [s] (rounded up to a whole number of periods).

    Raises
    ------
    SetupError
        If the realistic loop refuses the set-up (e.g. ``Ts`` over a twentieth of the sway period).
    """
    from gantrylab.app.web.setup import SetupError
    from gantrylab.control.law import TwoLoopPID
    from gantrylab.control.task import task_for
    from gantrylab.model.numeric import crane_model
    from gantrylab.sim.drives import ForceActuator, IdealDrive
    from gantrylab.sim.loop import run_loop
    from gantrylab.studies.campaign.realistic import CONTROL_PERIOD, realistic_loop

    Ts = CONTROL_PERIOD if gains.Ts is None else float(gains.Ts)
    drive = IdealDrive() if real.drive is None else ForceActuator(time_constant=real.drive[0], slew_rate=real.drive[1])
    try:
        loop = realistic_loop(prep.params, task_for(prep.params, prep.path.d), Ts=Ts, drive=drive)
    except GantrylabError as exc:
        raise SetupError({"Ts": str(exc).removeprefix("Ts: ")}) from None
    sensors = None
    if real.sensors is not None:
        xc, tc, noise, latency, seed = real.sensors
        loop = dataclasses.replace(loop, x_counts=xc, theta_counts=tc, theta_noise=noise)
        sensors = loop.sensors(seed)
        if latency:
            for name, s in sensors.channels.items():
                if hasattr(s, "delay"):
                    sensors.channels[name] = dataclasses.replace(s, delay=latency)
    span = Ts * math.ceil(t_end / Ts - 1e-9)
    disturbances = []
    if real.wind is not None:
        sway, gusts, seed = real.wind
        disturbances = [loop.wind(sway / loop.theta_band, gusts, seed, span)]
    model = crane_model(prep.params, "forced")
    ctl = TwoLoopPID(model, gains.replace(Ts=Ts), prep.path)
    z0 = model.state(theta=prep.theta0, x=prep.x0)
    return run_loop(
        model, ctl, (0.0, span), z0, drive=loop.drive, sensors=sensors, disturbances=disturbances,
        substeps=loop.substeps,
    )  # fmt: skip
