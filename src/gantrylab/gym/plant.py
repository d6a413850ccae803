r"""A crane prepared for stepping: its compiled loop of held commands, its constants and its names.

:func:`plant_for` takes the paper's crane (a :class:`~gantrylab.params.CraneParams`,
run in its ``forced`` configuration: no spring, friction, the cart's force) or a
member of the family (a :class:`~gantrylab.model.family.description.CraneDescription`)
and the drive of each input, and gives a :class:`Plant`: the engine's loop of
the crane with :func:`~gantrylab.control.held_form.held_command_form` (generated
from the symbolic model and compiled on first use, then cached), the loop's
constants for every lane, and the names, holding commands and scales the
environments use.

The observed state is the crane's own state in the order its simulation
reports it: :math:`(\theta, \dot\theta, x, \dot x)` for the paper's crane
(:func:`gantrylab.simulate`), the coordinates then their speeds for a member
(:func:`gantrylab.sim.member.simulate_member`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gantrylab.control.task import ACCELERATION_FRACTION, equivalent_length
from gantrylab.errors import OptionError
from gantrylab.fast.dop853 import LANES
from gantrylab.fast.engine import CompiledLoop, compile_loop
from gantrylab.model.family.description import CraneDescription
from gantrylab.model.family.numeric import member_model
from gantrylab.model.numeric import crane_model
from gantrylab.params import CraneParams
from gantrylab.sim.drives import Drive, IdealDrive, SpeedDrive

__all__ = ["Plant", "plant_for"]


@dataclass(frozen=True)
class Plant:
    r"""A crane compiled for stepping (see :func:`plant_for`).

    Attributes
    ----------
    loop : CompiledLoop
        The crane with held commands through its drives.
    constants : numpy.ndarray
        One lane block's constants (every lane the same crane): ``(NC * LANES,)``.
    observed : tuple of str
        The observed states, in the order of the crane's simulation.
    rows : numpy.ndarray
        The loop-state row of each observed state.
    inputs : tuple of str
        The inputs, in the loop's order.
    units : dict
        The unit of every observed state and input.
    holding : numpy.ndarray
        The commands that hold the crane at rest at its initial state (a hoist holds the load).
    force_scale : numpy.ndarray
        Per input, the force (or torque) that accelerates its axis at
        :data:`~gantrylab.control.task.ACCELERATION_FRACTION` of g: the moved mass at rest
        (the mass matrix's diagonal entry) times g/20.
    z0 : numpy.ndarray
        The initial state at rest (observed order; the rope at its length).
    travel, sway, rope : tuple of str
        The travel coordinates, the sway angles and the rope length (``("l",)`` or ``()``).
    pendulum_length : float
        The length of the equivalent simple pendulum at the start [m].
    damping_rate : float
        The fastest decay rate of the viscous friction at rest [1/s]: the largest eigenvalue of
        :math:`M^{-1} D`, :math:`D = -\partial f/\partial\dot q`.
    rope_range : tuple or None
        The rope's range [m] of a hoisting crane.
    drives : tuple of Drive
    description : CraneDescription or None
    params : CraneParams or None
    """

    loop: CompiledLoop
    constants: np.ndarray
    observed: tuple
    rows: np.ndarray
    inputs: tuple
    units: dict
    holding: np.ndarray
    force_scale: np.ndarray
    z0: np.ndarray
    travel: tuple
    sway: tuple
    rope: tuple
    pendulum_length: float
    damping_rate: float
    rope_range: tuple | None
    drives: tuple
    description: CraneDescription | None
    params: CraneParams | None

    @property
    def command_row(self) -> int:
        """The loop-state row of the first held command."""
        return self.loop.state_names.index(f"cmd.{self.inputs[0]}")

    def loop_state(self, z, commands) -> np.ndarray:
        """The loop's state ``(ny,)`` from a plant state (observed order) and the held commands.

        Each drive starts in steady state, giving its command's output with its axis at the
        state's conjugate velocity (the travel speed, the winding speed).
        """
        y = np.zeros(len(self.loop.state_names))
        y[self.rows] = z
        i = self.command_row
        y[i : i + len(self.inputs)] = commands
        for k, (name, drive) in enumerate(zip(self.inputs, self.drives)):
            if drive.n_states:
                x = drive.initial_state(self.holding[k], 0.0)
                for j, v in enumerate(x):
                    y[self.loop.state_names.index(f"{name}.x{j}")] = v
        return y


def _plant_key(crane) -> tuple[str, object]:
    if isinstance(crane, CraneParams):
        return "paper-forced", None
    return f"member|{crane.skeleton()!r}|friction=True", crane.skeleton()


def _check_drive(name: str, drive) -> Drive:
    if drive is None:
        return IdealDrive()
    if isinstance(drive, IdealDrive):
        return drive
    if isinstance(drive, SpeedDrive):
        if not (math.isinf(drive.force_limit) and math.isinf(drive.accel_limit)):
            raise OptionError(
                f"drive of {name}: a SpeedDrive with force_limit = {drive.force_limit:g}, accel_limit = "
                f"{drive.accel_limit:g}; allowed: both None (the compiled step runs the drive's P or PI loop "
                "exactly, without limits or ramps)"
            )
        return drive
    raise OptionError(
        f"drive of {name} is a {type(drive).__name__}; allowed: IdealDrive (a force command) or SpeedDrive "
        "(a speed command) without limits"
    )


def plant_for(crane, drives: Mapping[str, Drive] | None = None) -> Plant:
    """The :class:`Plant` of ``crane`` with ``drives`` (by input name; default ideal drives: force commands).

    Parameters
    ----------
    crane : CraneParams or CraneDescription
        The paper's crane (in its forced configuration) or a planar or overhead member.
    drives : mapping of str to Drive, optional
        :class:`~gantrylab.sim.drives.IdealDrive` or a
        :class:`~gantrylab.sim.drives.SpeedDrive` without limits, per input.

    Raises
    ------
    OptionError
        An unknown input, a drive that the compiled step cannot run exactly, or a crane of another kind.
    """
    if isinstance(crane, CraneDescription) and crane.type == "paper":
        raise OptionError("the paper's crane is given as CraneParams (gantrylab.CraneParams.preset('paper'))")
    if not isinstance(crane, CraneParams | CraneDescription):
        raise OptionError(f"crane is a {type(crane).__name__}; allowed: CraneParams or a CraneDescription")
    inputs = ("F",) if isinstance(crane, CraneParams) else tuple(crane.inputs)
    drives = dict(drives or {})
    for name in drives:
        if name not in inputs:
            raise OptionError(f"drives: {name!r} is not an input; allowed: {', '.join(inputs)}")
    dlist = tuple(_check_drive(n, drives.get(n)) for n in inputs)
    return _plant(crane, dlist)


@lru_cache(maxsize=32)
def _plant(crane, dlist: tuple) -> Plant:
    """The plant of a checked crane and its drives (one per input), made once per process."""
    from gantrylab.control.held_form import held_command_form

    paper = isinstance(crane, CraneParams)
    model = crane_model(crane, "forced") if paper else member_model(crane, friction=True)
    inputs = ("F",) if paper else tuple(crane.inputs)
    counts = tuple(d.n_states for d in dlist)
    plant_key, skeleton = _plant_key(crane)

    def build():
        if paper:
            from gantrylab.model.crane import crane_system

            system = crane_system(spring=False, friction=True, force=True)
        else:
            from gantrylab.model.family.build import member_system

            system = member_system(skeleton, friction=True)
        law = held_command_form(system, counts)
        return system, law, f"The crane {system.name} with its commands held through linear drives."

    law_key = f"held-command|drive-states={','.join(str(c) for c in counts)}"
    loop = compile_loop(plant_key, law_key, build)
    observed = tuple(model.state_names)
    rows = np.array([loop.state_names.index(n) for n in observed], dtype=np.int64)
    n = len(observed) // 2
    coords = loop.state_names[:n]
    z0 = np.asarray(model.state(), dtype=float)
    q0 = np.array([z0[observed.index(c)] for c in coords])
    Mq = np.asarray(model.mass_matrix(q0), dtype=float)
    f0 = np.asarray(model.forcing(q0, np.zeros(n), np.zeros(len(inputs))), dtype=float)
    Bm = np.column_stack(
        [
            np.asarray(model.forcing(q0, np.zeros(n), np.eye(len(inputs))[k]), dtype=float) - f0
            for k in range(len(inputs))
        ]
    )
    D = -np.column_stack(
        [np.asarray(model.forcing(q0, np.eye(n)[i], np.zeros(len(inputs))), dtype=float) - f0 for i in range(n)]
    )
    damping = float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(Mq, D)))))
    holding = np.linalg.lstsq(Bm, -f0, rcond=None)[0]
    holding[np.abs(holding) < 1e-12 * (1.0 + np.abs(holding).max())] = 0.0
    g = float(crane.g if paper else crane.values["g"])
    scale = np.array([ACCELERATION_FRACTION * g * Mq[int(np.argmax(np.abs(Bm[:, k]))), int(np.argmax(np.abs(Bm[:, k])))]
                      for k in range(len(inputs))])  # fmt: skip
    units = dict(zip(observed, _units(observed)))
    units.update({u: ("N*m" if u == "tau_h" else "N") for u in inputs})
    if paper:
        P = np.array([float(getattr(crane, p)) for p in loop.param_names])
        travel, sway, rope, le, rng = ("x",), ("theta",), (), equivalent_length(crane), None
    else:
        P = np.array([float(crane.values[p]) for p in loop.param_names])
        travel = tuple(c for c in crane.coordinates if c in ("x", "y"))
        sway, rope = tuple(crane.sway_names), (("l",) if crane.hoisted else ())
        le = float(crane.values["l"]) + float(crane.values.get("l_2", 0.0))
        rng = tuple(crane.rope_range) if crane.hoisted else None
    G = []
    for name, d in zip(inputs, dlist):
        lin = d.linear()
        vals = {f"{name}.D": lin.D, f"{name}.G": lin.G}
        for i in range(d.n_states):
            vals.update({f"{name}.A.{i}.{j}": lin.A[i, j] for j in range(d.n_states)})
            vals.update({f"{name}.B.{i}": lin.B[i], f"{name}.E.{i}": lin.E[i], f"{name}.C.{i}": lin.C[i]})
        G += [(gname, vals[gname]) for gname in loop.gain_names if gname.startswith(f"{name}.")]
    order = dict(G)
    Gv = np.array([order[gname] for gname in loop.gain_names], dtype=float)
    constants = _constants(loop, P, Gv)
    return Plant(
        loop=loop,
        constants=constants,
        observed=observed,
        rows=rows,
        inputs=inputs,
        units=units,
        holding=holding,
        force_scale=scale,
        z0=z0,
        travel=travel,
        sway=sway,
        rope=rope,
        pendulum_length=le,
        damping_rate=damping,
        rope_range=rng,
        drives=dlist,
        description=None if paper else crane,
        params=crane if paper else None,
    )


def _units(names) -> list[str]:
    out = []
    for s in names:
        base = s[: -len("_dot")] if s.endswith("_dot") else s
        lin = base in ("x", "y", "l")
        out.append(("m" if lin else "rad") + ("/s" if s.endswith("_dot") else ""))
    return out


def _constants(loop: CompiledLoop, P: np.ndarray, G: np.ndarray) -> np.ndarray:
    """One block's constants from the loop's ``prep``, every lane the same run."""
    from gantrylab.fast.tables import table_array

    nc = loop.n_constants
    C = np.zeros(nc * LANES)
    prep = loop.function("prep")
    prep = getattr(prep, "fn", prep)
    TAB = table_array(())
    Pm, Gm = np.ascontiguousarray(P[None, :]), np.ascontiguousarray(G[None, :])
    for j in range(LANES):
        prep(Pm, Gm, TAB, 0, C, j)
    return C
