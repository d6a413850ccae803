"""The MuJoCo cross-check: parts, MJCF, runs and their agreement."""

import csv
import json
import math

import mujoco
import numpy as np
import pytest

from gantrylab import OptionError, ParameterError, crane_model
from gantrylab.app.jobs.crosscheck import run_crosscheck
from gantrylab.control.base import Controller
from gantrylab.studies.crosscheck import (
    MATERIALS,
    Block,
    CraneParts,
    DemoController,
    Rod,
    Sphere,
    compare,
    crosscheck,
    mjcf_xml,
    mujoco_model,
    mujoco_response,
    params_from_parts,
    parts_from_params,
    reference_response,
    run_setup,
    state_to_mujoco,
    write_mjcf,
)


class PDI(Controller):
    """PD on the cart position toward 0.3 m plus an integrator state (continuous or sampled)."""

    state_names = ("integral",)

    def __init__(self, Ts=None, kp=6.0, kd=2.0, ki=2.0, target=0.3):
        self.Ts, self.kp, self.kd, self.ki, self.target = Ts, kp, kd, ki, target

    def derivative(self, t, z, s):
        return np.array([self.target - z[2]])

    def output(self, t, z, s):
        return self.kp * (self.target - z[2]) - self.kd * z[3] + self.ki * s[0]


# ----------------------------------------------------------------------------- parts
def test_parts_from_geometry_and_material():
    sph = Sphere(0.02, "aluminium")
    assert sph.mass == pytest.approx(2700 * 4 / 3 * math.pi * 0.02**3, rel=1e-15)
    assert sph.inertia == pytest.approx(np.full(3, 0.4 * sph.mass * 0.02**2), rel=1e-15)
    rod = Rod(0.2, 0.003, 7850.0)
    assert rod.mass == pytest.approx(7850 * math.pi * 0.003**2 * 0.2, rel=1e-15)
    assert rod.com == pytest.approx([0, 0, -0.1])
    assert rod.inertia[0] == pytest.approx(rod.slender_inertia + rod.radius_inertia_term, rel=1e-14)
    box = Block((0.1, 0.05, 0.04), "steel")
    assert box.mass == pytest.approx(7850 * 2e-4, rel=1e-14)
    p = params_from_parts(CraneParts(box, rod, sph), g=9.81, K=100.0, b1=0.1, b2=0.5)
    assert (p.M, p.m1, p.m2, p.l, p.r) == (box.mass, sph.mass, rod.mass, 0.2, 0.02)
    with pytest.raises(ParameterError, match="material 'unobtainium' is unknown"):
        Sphere(0.02, "unobtainium")
    with pytest.raises(ParameterError, match=r"rod radius \[m\] = -0.001 is invalid"):
        Rod(0.2, -0.001, "steel")
    with pytest.raises(TypeError):
        MATERIALS["gold"] = 19300.0  # read-only table


def test_paper_masses_are_used_as_they_are(paper):
    parts = parts_from_params(paper)
    assert parts.cart.mass == pytest.approx(paper.M, rel=1e-15)
    assert parts.rod.mass == pytest.approx(paper.m2, rel=1e-15)
    assert parts.sphere.mass == pytest.approx(paper.m1, rel=1e-15)
    assert round(parts.sphere.density) == 2636  # the paper's sphere is aluminium-like
    # the slender-rod model leaves out m2 a^2/4: tiny against the pendulum's inertia
    assert parts.rod.radius_inertia_term < 1e-3 * paper.m1 * paper.l**2


# ----------------------------------------------------------------------------- MJCF
@pytest.mark.parametrize("config", ["free", "forced", "full"])
def test_mjcf_masses_inertias_and_joints_equal_the_model(paper, config):
    m = mujoco_model(paper, config, timestep=1e-3)
    body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(m.nbody)}
    cart, rod, sph = body["cart"], body["rod"], body["sphere"]
    assert m.body_mass[cart] == paper.M and m.body_mass[rod] == paper.m2 and m.body_mass[sph] == paper.m1
    assert m.body_ipos[rod] == pytest.approx([0, 0, -paper.l / 2], abs=1e-17)
    assert m.body_pos[sph] == pytest.approx([0, 0, -paper.l], abs=1e-17)
    assert m.body_inertia[rod][1] == pytest.approx(paper.m2 * paper.l**2 / 12, rel=1e-15)
    assert m.body_inertia[sph] == pytest.approx(np.full(3, 0.4 * paper.m1 * paper.r**2), rel=1e-15)
    slide, hinge = 0, 1
    assert m.jnt_type[slide] == mujoco.mjtJoint.mjJNT_SLIDE and m.jnt_type[hinge] == mujoco.mjtJoint.mjJNT_HINGE
    cfg = {"free": (True, False), "forced": (False, True), "full": (True, True)}[config]
    assert m.jnt_stiffness[slide] == (paper.K if cfg[0] else 0.0)
    assert m.dof_damping.tolist() == ([paper.b2, paper.b1] if cfg[1] else [0.0, 0.0])
    assert not np.any(m.dof_armature) and not np.any(m.dof_frictionloss)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.gravity.tolist() == [0.0, 0.0, -paper.g]
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_ENERGY
    assert m.nu == (1 if config != "free" else 0)


def test_hinge_sign_matches_theta(paper):
    """theta > 0 puts the sphere at x + l sin(theta), -l cos(theta): the model's convention."""
    m = mujoco_model(paper, "free")
    d = mujoco.MjData(m)
    th, x = 0.4, 0.05
    d.qpos[:], d.qvel[:] = state_to_mujoco([th, 0.0, x, 0.0])
    mujoco.mj_forward(m, d)
    sph = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "sphere")
    assert d.xpos[sph] == pytest.approx([x + paper.l * math.sin(th), 0, -paper.l * math.cos(th)], abs=1e-15)


@pytest.mark.parametrize("config", ["free", "forced"])
def test_mujoco_energy_equals_model_energy(paper, config):
    """Same masses, inertias and energy zero: data.energy == model.energy at random states."""
    m = mujoco_model(paper, config)
    d = mujoco.MjData(m)
    model = crane_model(paper, config)
    rng = np.random.default_rng(5)
    for z in rng.uniform(-2, 2, size=(20, 4)):
        d.qpos[:], d.qvel[:] = state_to_mujoco(z)
        mujoco.mj_forward(m, d)
        assert d.energy.sum() == pytest.approx(float(model.energy(z)), abs=1e-14 * paper.energy_scale * 10)


def test_write_mjcf_is_loadable(paper, tmp_path):
    path = write_mjcf(tmp_path / "crane.xml", paper, "forced", timestep=5e-4)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.opt.timestep == 5e-4 and m.nu == 1
    assert path.read_text() == mjcf_xml(paper, "forced", timestep=5e-4)


# ----------------------------------------------------------------------------- runs
def test_free_response_10s_at_h_1e4(paper):
    """The claim: over 10 s at h = 1e-4 s, max|dtheta| < 1e-6 rad and max|dx| < 1e-7 m."""
    setup = run_setup("free", 10.0)
    mj = mujoco_response(paper, setup, 1e-4)
    ref = reference_response(paper, setup, mj.t)
    c = compare(paper, ref, mj, setup.config, 1e-4)
    assert mj.t[-1] == pytest.approx(10.0) and mj.t.size == 100001
    assert c.max_abs_theta_diff < 1e-6
    assert c.max_abs_x_diff < 1e-7
    assert c.max_abs_energy_diff < 1e-8 * paper.energy_scale


@pytest.mark.parametrize("run,t_end", [("free", 3.0), ("open-loop", 3.0)])
def test_convergence_ratio_is_rk4(paper, run, t_end):
    """Halving MuJoCo's step from 1e-3 to 5e-4 s divides the difference by ~16 (the 2 s step included)."""
    r = crosscheck(paper, run, timestep=1e-3, t_end=t_end)
    assert 12 <= r.convergence_ratio <= 20
    assert 12 <= r.convergence_ratio_x <= 20
    assert r.comparison.max_abs_theta_diff < 1e-6


@pytest.mark.parametrize("Ts", [None, 0.01], ids=["continuous", "sampled"])
def test_closed_loop_is_fourth_order(paper, Ts):
    """A controller with an internal state, evaluated in every RK4 stage (or sampled with ZOH on both sides)."""
    r = crosscheck(paper, "closed-loop", timestep=2e-3, t_end=4.0, controller=PDI(Ts=Ts))
    assert r.ours["x"][-1] == pytest.approx(0.3, abs=0.05)  # it does move the cart
    assert r.comparison.max_abs_theta_diff < 1e-9 and r.comparison.max_abs_x_diff < 1e-9
    assert 12 <= r.convergence_ratio <= 20
    assert r.comparison.energy_model_mismatch < 1e-15
    # the controller's state (an actuator activation in MuJoCo) follows ours
    assert np.max(np.abs(r.mujoco.controller_states - r.ours.controller_states)) < 1e-9


def test_order_over_several_steps(paper):
    """The observed order of the continuous closed loop from three step sizes is 4 within 0.2."""
    setup = run_setup("closed-loop", 2.0, PDI(kp=30.0, kd=4.0, ki=10.0))
    diffs = []
    for h in (4e-3, 2e-3, 1e-3):
        mj = mujoco_response(paper, setup, h)
        diffs.append(compare(paper, reference_response(paper, setup, mj.t), mj, setup.config, h).max_abs_theta_diff)
    orders = np.log2(np.array(diffs[:-1]) / np.array(diffs[1:]))
    assert orders == pytest.approx([4.0, 4.0], abs=0.2)


def test_random_parameters_change_both_sides_alike(paper):
    """At random parameter sets both sides agree; the parameter change itself is far larger."""
    rng = np.random.default_rng(2024)
    base = crosscheck(paper, "free", timestep=1e-3, t_end=2.0, half_step=False)
    for _ in range(4):
        p = paper.replace(
            l=rng.uniform(0.1, 0.5),
            m1=rng.uniform(0.02, 0.5),
            m2=rng.uniform(0.0, 0.1),
            M=rng.uniform(0.2, 2.0),
            r=rng.uniform(0.005, 0.05),
            K=rng.uniform(20, 200),
            b1=rng.uniform(0.0, 0.2),
            b2=rng.uniform(0.0, 1.0),
        )
        runs = {run: crosscheck(p, run, timestep=1e-3, t_end=2.0, half_step=False) for run in ("free", "open-loop")}
        for run, r in runs.items():
            assert r.comparison.max_abs_theta_diff < 1e-6, (run, p)
            assert r.comparison.max_abs_x_diff < 1e-7, (run, p)
            assert r.comparison.energy_model_mismatch < 1e-12 * p.energy_scale
        free = runs["free"]
        change = np.max(np.abs(free.mujoco["theta"] - base.mujoco["theta"]))
        assert change > 1e4 * free.comparison.max_abs_theta_diff


def test_a_modelling_error_is_detected(paper):
    """MuJoCo with a 1 % heavier sphere does not agree with our model: the check has teeth."""
    setup = run_setup("free", 2.0)
    mj = mujoco_response(paper.replace(m1=paper.m1 * 1.01), setup, 1e-3)
    c = compare(paper, reference_response(paper, setup, mj.t), mj, setup.config, 1e-3)
    assert c.max_abs_theta_diff > 1e-3


def test_controller_exceptions_propagate_and_callback_is_restored(paper):
    class Boom(PDI):
        def output(self, t, z, s):
            if t > 0.05:
                raise ZeroDivisionError("controller failed")
            return 0.0

    with pytest.raises(ZeroDivisionError, match="controller failed"):
        mujoco_response(paper, run_setup("closed-loop", 0.2, Boom()), 1e-3)
    assert mujoco.get_mjcb_control() is None


def test_foreign_mujoco_callbacks_neither_leak_in_nor_get_lost(paper):
    def push(m, d):  # a user's own callback, e.g. from another simulation in the same process
        d.ctrl[:] = 1.0

    mujoco.set_mjcb_control(push)
    try:
        r = crosscheck(paper, "open-loop", timestep=1e-3, t_end=0.5, half_step=False)
        assert mujoco.get_mjcb_control() is push
    finally:
        mujoco.set_mjcb_control(None)
    assert r.comparison.max_abs_x_diff < 1e-9


# ----------------------------------------------------------------------------- job
def test_run_crosscheck_writes_files_and_summary(paper, tmp_path):
    summary, text = run_crosscheck(paper, tmp_path, run="all", t_end=2.5, controller=PDI())
    assert summary["exit_code"] == 0 and summary["passed"]
    for name in ("free", "open-loop", "closed-loop"):
        s = summary["runs"][name]
        for key in (
            "max_abs_theta_diff",
            "max_abs_x_diff",
            "rms_theta_diff",
            "rms_x_diff",
            "timestep",
            "convergence_ratio",
        ):
            assert isinstance(s[key], float), (name, key)
        assert s["timestep"] == 1e-3
        for stem in ("overlay", "difference", "energy"):
            assert (tmp_path / f"{name}_{stem}.png").stat().st_size > 0
            assert (tmp_path / f"{name}_{stem}.svg").stat().st_size > 0
        with open(tmp_path / f"{name}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[0][:3] == ["t [s]", "theta_ours [rad]", "theta_mujoco [rad]"]
        assert "x_mujoco [m]" in rows[0] and "energy_mujoco [J]" in rows[0]
        assert len(rows) == 2 + 2500
    assert json.loads((tmp_path / "crosscheck.json").read_text())["exit_code"] == 0
    assert (tmp_path / "crane_free.xml").exists() and (tmp_path / "crane_forced.xml").exists()
    assert "free" in text and "exit code 0" in text


def test_run_crosscheck_fails_beyond_tolerance(paper, tmp_path):
    summary, text = run_crosscheck(paper, tmp_path, run="free", tolerance=1e-12, t_end=1.0, figures=False)
    assert summary["exit_code"] == 1 and not summary["runs"]["free"]["passed"]
    assert "WORSE THAN TOLERANCE" in text


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"run": "sideways"}, r"run = 'sideways' is unknown; allowed: free, open-loop, closed-loop, all"),
        ({"timestep": -1e-3}, r"timestep = -0.001 is invalid; allowed: a finite number in \(0, 0.1\] \[s\]"),
        ({"timestep": 0.0}, r"timestep = 0.0 is invalid"),
        ({"timestep": float("nan")}, r"timestep = nan is invalid"),
        ({"tolerance": -1.0}, r"tolerance = -1.0 is invalid; allowed: a finite number > 0"),
        ({"tolerance": 0}, r"tolerance = 0 is invalid"),
        ({"timestep": 3e-3, "run": "open-loop"}, r"force switch time = 2.0 s is not a whole number of MuJoCo steps"),
        ({"controller": "pid", "run": "closed-loop"}, r"controller must be a gantrylab Controller"),
    ],
)
def test_bad_inputs_raise_option_error(paper, tmp_path, kwargs, message):
    with pytest.raises(OptionError, match=message) as info:
        run_crosscheck(paper, tmp_path, t_end=kwargs.pop("t_end", 6.0), figures=False, **kwargs)
    assert "\n" not in str(info.value)


def test_bad_run_and_duration_in_the_api(paper):
    with pytest.raises(OptionError, match="run = 'bogus' is unknown"):
        crosscheck(paper, "bogus")
    with pytest.raises(OptionError, match=r"t_end = -1.0 is invalid; allowed: a finite number in \(0, 1000\]"):
        run_setup("free", -1.0)
    with pytest.raises(OptionError, match="does not divide t_end"):
        crosscheck(paper, "free", timestep=0.003, t_end=1.0)
    with pytest.raises(OptionError, match="config = 'wobbly' is unknown"):
        mjcf_xml(paper, "wobbly")


def test_demo_controller_is_the_default():
    assert isinstance(run_setup("closed-loop").controller, DemoController)
