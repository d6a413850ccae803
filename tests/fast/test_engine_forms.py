"""The engine's design loop (fast.loops.design_loop): each of its laws on a perturbed plant against the Python
controller it stands for, designed on the nominal crane; the laws not chosen stay still; the tables' checks."""

import numpy as np
import pytest

from gantrylab import CraneParams, simulate
from gantrylab.control.base import PiecewiseConstantForce
from gantrylab.control.flatness import FlatnessController, rest_to_rest_trajectory
from gantrylab.control.law import TwoLoopPID, gains_preset
from gantrylab.control.lqr import LQRDesign, LQRTracker
from gantrylab.control.path import TanhPath
from gantrylab.errors import OptionError
from gantrylab.fast.loops import (
    DESIGN_LAWS,
    design_loop,
    feedforward_rows,
    flatness_rows,
    lqr_tracker_rows,
    pid_rows,
    stack_rows,
)
from gantrylab.model.numeric import crane_model
from gantrylab.studies.compare.designs import FeedforwardLQR, Saturated

PLANT = ("theta", "theta_dot", "x", "x_dot")
LIMIT = 1.0
T_END = 5.0


def _lqr(model):
    """An LQR design of the linearised crane (scipy's Riccati solver)."""
    import scipy.linalg as sla

    from gantrylab.model.linearize import linearize

    lin = linearize(model)
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    Q = np.diag([1e3, 1.0, 1e2, 1.0])
    P = sla.solve_continuous_are(A, B, Q, np.eye(1))
    return LQRDesign(K=B.T @ P, P=P, eigenvalues=np.zeros(4), riccati_residual=0.0, Q=Q, R=np.eye(1))


@pytest.fixture(scope="module")
def setup(fast_kernels):
    """The loop (compiled by the shared run of the engine's kernels), the nominal crane, a plant with a
    20 % longer rope and one design of each law on it."""
    nominal = CraneParams.preset("paper")
    plant = nominal.replace(l=1.2 * nominal.l)
    nom = crane_model(nominal, "forced")
    path = TanhPath(d=0.5, T=2.0, alpha=3.0)
    design = _lqr(nom)
    K = design.K[0]
    profile = PiecewiseConstantForce((0.4, 0.9, 1.3), (0.9, -0.9, 0.3, 0.0))
    controllers = {
        "pid": TwoLoopPID(nom, gains_preset("tuned").replace(limit=LIMIT), path),
        "lqr": LQRTracker(nom, design, path, limit=LIMIT),
        "ff": FeedforwardLQR(nom, profile, K, 0.3),
        "profile": profile,
        "flat": FlatnessController(rest_to_rest_trajectory(nom, 0.4, 1.6), K, force_limit=LIMIT),
    }
    loop = design_loop()
    rows = {
        "pid": pid_rows(loop, plant, controllers["pid"]),
        "lqr": lqr_tracker_rows(loop, plant, controllers["lqr"]),
        "ff": feedforward_rows(loop, plant, profile, K, nom, 0.3, LIMIT),
        "profile": feedforward_rows(loop, plant, profile, limit=LIMIT),
        "flat": flatness_rows(loop, plant, controllers["flat"]),
    }
    P, G, TAB = stack_rows(loop, rows.values())
    res = loop.run(P, G, np.zeros(4), (0.0, T_END), rtol=1e-11, atol=1e-13, trajectories=True, tables=TAB)
    runs = {name: res.trajectories[k] for k, name in enumerate(rows)}
    return loop, crane_model(plant, "forced"), controllers, runs, res.status, K


@pytest.mark.parametrize("name", ["pid", "lqr", "ff", "profile", "flat"])
def test_each_law_runs_as_its_controller_clipped_at_the_limit(setup, name):
    loop, plant, controllers, runs, status, _ = setup
    assert np.all(status[:, 0] == 1)
    ref = simulate(plant, (0.0, T_END), np.zeros(4), controller=Saturated(controllers[name], LIMIT), rtol=1e-12,
                   atol=1e-14)  # fmt: skip
    Y = runs[name]
    E = Y[:, [loop.column(c) for c in PLANT]]
    R = np.column_stack([ref[c] for c in PLANT])
    assert np.max(np.abs(E - R)) < 1e-8
    F = Y[:, loop.column("F")]
    assert np.max(np.abs(F - ref["F"])) < 1e-6
    assert np.max(np.abs(F)) <= LIMIT


def test_the_limit_is_reached_and_the_raw_command_kept(setup):
    loop, _, _, runs, status, _ = setup
    for name in ("pid", "ff", "flat"):  # these designs ask for more than the limit on this plant
        Y = runs[name]
        assert np.max(np.abs(Y[:, loop.column("F")])) == LIMIT
        assert np.max(np.abs(Y[:, loop.column("F_raw")])) > LIMIT
    assert np.all(status[[0, 2, 4], 4] >= 1)  # located switches into the limit


def test_the_laws_not_chosen_stay_still(setup):
    loop, _, _, runs, _, _ = setup
    for name, Y in runs.items():
        law = DESIGN_LAWS[0] if name == "lqr" else ("ff" if name == "profile" else name)
        for c in loop.state_names[loop.plant_states :]:
            moves = np.ptp(Y[:, loop.column(c)]) > 0
            assert moves == c.startswith(law + "."), (name, c)


def test_a_law_index_that_names_no_law_fails_the_run(setup):
    loop, _, controllers, _, _, _ = setup
    P, G, TAB = stack_rows(loop, [pid_rows(loop, CraneParams.preset("light"), controllers["pid"])])
    G[0, loop.gain_names.index("law")] = len(DESIGN_LAWS)
    res = loop.run(P, G, np.zeros(4), (0.0, 1.0), tables=TAB)
    assert res.status[0, 0] in (2, 3)  # its NaN command: the steps shrink to nothing, or the state diverges


def test_table_rows_and_arrays_are_checked(setup):
    loop, _, controllers, _, _, _ = setup
    P, G, TAB = stack_rows(loop, [feedforward_rows(loop, CraneParams.preset("light"), controllers["profile"])])
    assert set(loop.table_gains) == {"ff.table.force", "ff.table.phase", "flat.table.phase"}
    bad = G.copy()
    bad[0, loop.gain_names.index("ff.table.force")] = 3.0
    with pytest.raises(OptionError, match=r"gain ff\.table\.force = 3\.0: not a row of the tables; allowed: 0 \.\. 2"):
        loop.run(P, bad, np.zeros(4), (0.0, 1.0), tables=TAB)
    with pytest.raises(OptionError, match=r"tables: shape \(3, 3\)"):
        loop.run(P, G, np.zeros(4), (0.0, 1.0), tables=np.zeros((3, 3)))
    with pytest.raises(OptionError, match=r"gain ff\.table\.force = 1\.0: not a row"):
        loop.run(P, G, np.zeros(4), (0.0, 1.0))  # the default: one empty table


def test_designs_the_loop_does_not_run_are_refused(setup):
    loop, _, controllers, _, _, K = setup
    nom = controllers["pid"].model
    light = CraneParams.preset("light")
    sampled = TwoLoopPID(nom, gains_preset("tuned").replace(Ts=0.01), controllers["pid"].path)
    with pytest.raises(OptionError, match="continuous TwoLoopPID"):
        pid_rows(loop, light, sampled)
    linear = FlatnessController(rest_to_rest_trajectory(nom, 0.4, 1.6, trajectory="linear"), K)
    with pytest.raises(OptionError, match="nonlinear trajectory"):
        flatness_rows(loop, light, linear)
    smooth = FlatnessController(rest_to_rest_trajectory(nom, 0.4, 1.6, smoothness=6), K)
    with pytest.raises(OptionError, match="not a polynomial of 9 coefficients"):
        flatness_rows(loop, light, smooth)
    with pytest.raises(OptionError, match="K needs the model"):
        feedforward_rows(loop, light, controllers["profile"], K)
