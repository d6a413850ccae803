"""The names users import today keep working: the public API and every CLI command and option.

Where a module moved, its old path is an alias that gives a DeprecationWarning
and the same objects as the new home.
"""

from __future__ import annotations

import argparse
import importlib
import json
import warnings
from pathlib import Path

import pytest

#: Public names by module path, as users import them.
PUBLIC = {
    "gantrylab": [
        "CraneParams",
        "preset",
        "load_params",
        "apply_overrides",
        "CraneConfig",
        "CONFIGS",
        "crane_system",
        "crane_coefficients",
        "NumericModel",
        "crane_model",
        "Derivation",
        "derive",
        "simulate",
        "SimResult",
        "EnergySurface",
        "potential_surface",
        "level_x",
        "initial_condition_on_level",
        "GantrylabError",
        "ParameterError",
        "ConfigFileError",
        "OptionError",
        "SimulationError",
        "__version__",
    ],
    "gantrylab.fast": [
        "simulate_batch",
        "simulate_one",
        "BatchResult",
        "BATCH_FIELDS",
        "warm_up",
        "cache_dir",
        "load_kernels",
        "METRIC_NAMES",
        "SIGNAL_NAMES",
        "STATE_NAMES",
    ],
    "gantrylab.control": ["TanhPath", "PATH_DEFAULTS"],
    "gantrylab.control.base": ["Controller", "OpenLoop", "PiecewiseConstantForce"],
    "gantrylab.control.flatness": [
        "FlatOutput",
        "flat_output",
        "rest_to_rest_polynomial",
        "RestToRestTrajectory",
        "rest_to_rest_trajectory",
        "shortest_duration",
        "FlatnessController",
        "make_controller",
        "TRAJECTORIES",
        "DEFAULT_Q",
    ],
    "gantrylab.control.law": [
        "TwoLoopGains",
        "TwoLoopPID",
        "gains_preset",
        "load_gains",
        "GAIN_PRESETS",
        "resolve_gains",
    ],
    "gantrylab.control.lqr": ["LQRDesign", "lqr_gain", "LQRTracker"],
    "gantrylab.control.mpc": ["MPCController", "make_controller", "SOLVERS", "DEFAULT_Q"],
    "gantrylab.control.optimal": ["TimeOptimalMove", "time_optimal_move"],
    "gantrylab.control.path": ["TanhPath", "PATH_DEFAULTS", "path_expression"],
    "gantrylab.control.pid": ["PID"],
    "gantrylab.control.shaping": ["Shaper", "design_shaper", "SHAPERS", "residual_vibration", "insensitivity_width"],
    "gantrylab.plotting": ["save_figure", "response_plot", "energy_surface_plot", "energy_contour_plot"],
}

#: Old paths (alias modules) -> (new home, names users import from the old path).
MOVED = {
    "gantrylab.analysis": (
        "gantrylab.model.energy",
        [
            "EnergySurface",
            "potential_surface",
            "level_x",
            "level_x_expression",
            "initial_condition_on_level",
            "PAPER_LEVELS",
        ],
    ),
    "gantrylab.analysis.stability": (
        "gantrylab.studies.stability",
        ["linearize", "closed_loop_system", "stability", "StabilityReport"],
    ),
    "gantrylab.analysis.modes": ("gantrylab.model.modes", ["normal_modes", "small_oscillation_matrices"]),
    "gantrylab.analysis.audit": ("gantrylab.studies.audit", ["audit", "AuditReport"]),
    "gantrylab.control.tuning": (
        "gantrylab.studies.tuning",
        ["TuningSpec", "TuningResult", "tune", "evaluate", "lqi_start", "gains_from_vector"],
    ),
    "gantrylab.control.metrics": (
        "gantrylab.sim.metrics",
        ["run_metrics", "move_quantities", "step_metrics", "decay_rate"],
    ),
    "gantrylab.compare": (
        "gantrylab.studies.compare",
        [
            "compare",
            "run_compare",
            "Comparison",
            "Run",
            "standard_scenarios",
            "Scenario",
            "PERTURBATIONS",
            "REGISTRY",
            "DEFAULT_CONTROLLERS",
            "resolve_controllers",
            "arrival_time",
            "move_metrics",
        ],
    ),
    "gantrylab.sweep": (
        "gantrylab.studies.sweep",
        [
            "load_spec",
            "spec_from_mapping",
            "SweepSpec",
            "draw_design",
            "Design",
            "Uniform",
            "LogUniform",
            "Normal",
            "Grid",
            "run_sweep",
            "SweepResult",
            "summarize",
            "KEY_METRICS",
            "read_manifest",
            "read_rows",
        ],
    ),
    "gantrylab.crosscheck": (
        "gantrylab.studies.crosscheck",
        [
            "run_crosscheck",
            "DEFAULT_TOLERANCE",
            "CONVERGENCE_BAND",
            "write_crosscheck_csv",
            "mjcf_xml",
            "write_mjcf",
            "mujoco_model",
            "check_timestep",
            "state_to_mujoco",
            "state_from_mujoco",
            "DEFAULT_TIMESTEP",
            "HINGE_AXIS",
            "MATERIALS",
            "Block",
            "Rod",
            "Sphere",
            "CraneParts",
            "parts_from_params",
            "params_from_parts",
            "RUNS",
            "REFERENCE_RTOL",
            "REFERENCE_ATOL",
            "PAPER_OPEN_LOOP_FORCE",
            "PiecewiseConstantForce",
            "DemoController",
            "RunSetup",
            "run_setup",
            "Trajectory",
            "Comparison",
            "CrosscheckRun",
            "mujoco_response",
            "reference_response",
            "compare",
            "crosscheck",
        ],
    ),
    "gantrylab.crosscheck.runs": ("gantrylab.studies.crosscheck.runs", ["mujoco_response", "run_setup"]),
    "gantrylab.report": ("gantrylab.app.report", ["run_reproduce", "animate_csv"]),
    "gantrylab.report.pipeline": ("gantrylab.app.report.pipeline", ["run_reproduce"]),
    "gantrylab.cli": ("gantrylab.app.cli", ["main", "build_parser", "entry_point"]),
    "gantrylab.commands": ("gantrylab.app.jobs.paper", ["PAPER_X0", "run_derive", "run_energy"]),
    "gantrylab.paper": ("gantrylab.model.paper", ["NUMERIC_EQUATIONS", "INITIAL_X", "POTENTIAL_UT", "printed_match"]),
}

#: Names an old path takes from another home than its main one.
ELSEWHERE = {
    "run_sweep": "gantrylab.app.jobs.sweep",  # the job: the sweep and its figures, as before
    "run_compare": "gantrylab.app.jobs.compare",
    "arrival_time": "gantrylab.sim.metrics",
    "move_metrics": "gantrylab.sim.metrics",
    "run_crosscheck": "gantrylab.app.jobs.crosscheck",
    "write_crosscheck_csv": "gantrylab.app.jobs.crosscheck",
    "DEFAULT_TOLERANCE": "gantrylab.app.jobs.crosscheck",
    "CONVERGENCE_BAND": "gantrylab.app.jobs.crosscheck",
    "linearize": "gantrylab.model.linearize",
}

#: Every command and option of the CLI (positional arguments by their names).
CLI = {
    "derive": ("--config", "--json", "--latex", "--out", "--params", "--preset", "--set"),
    "energy": ("--json", "--level", "--levels", "--out", "--params", "--preset", "--set", "--theta"),
    "simulate": (
        "run",
        "--Ts",
        "--alpha",
        "--atol",
        "--distance",
        "--dt",
        "--duration",
        "--engine",
        "--force",
        "--force-duration",
        "--gains",
        "--json",
        "--limit",
        "--method",
        "--on-level",
        "--out",
        "--params",
        "--preset",
        "--rtol",
        "--set",
        "--t-end",
        "--theta0",
        "--x0",
    ),
    "stability": ("--Ts", "--gains", "--json", "--limit", "--long-run", "--out", "--params", "--preset", "--set"),
    "tune": ("--force-limit", "--install", "--json", "--maxiter", "--out", "--params", "--preset", "--set"),
    "modes": ("--json", "--no-check", "--out", "--params", "--preset", "--set"),
    "audit": ("--json", "--markdown", "--out", "--params", "--preset", "--set"),
    "crosscheck": (
        "run",
        "--Ts",
        "--alpha",
        "--distance",
        "--duration",
        "--gains",
        "--json",
        "--limit",
        "--out",
        "--params",
        "--preset",
        "--set",
        "--t-end",
        "--timestep",
        "--tolerance",
    ),
    "reproduce": ("--json", "--out", "--params", "--preset", "--quiet", "--set", "--workers"),
    "compare": (
        "--controllers",
        "--crane",
        "--distances",
        "--dt",
        "--force-limit",
        "--json",
        "--light-b1",
        "--no-figures",
        "--no-own-optimum",
        "--out",
        "--params",
        "--preset",
        "--set",
        "--t-end",
    ),
    "sweep": ("config", "--json", "--no-figures", "--out", "--quiet", "--resume", "--scheduler", "--workers"),
    "animate": ("csv", "--fps", "--json", "--out", "--params", "--preset", "--set", "--speed", "--t-max"),
}


@pytest.mark.parametrize("module", sorted(PUBLIC))
def test_public_names_import(module):
    mod = importlib.import_module(module)
    missing = [n for n in PUBLIC[module] if not hasattr(mod, n)]
    assert not missing, f"{module} lost {missing}"


@pytest.mark.parametrize("old", sorted(MOVED))
def test_moved_paths_warn_and_give_the_same_objects(old):
    import sys

    new, names = MOVED[old]
    for key in [k for k in sys.modules if k == old or k.startswith(old + ".")]:
        del sys.modules[key]  # import it afresh, so that the warning is given here
    with pytest.warns(DeprecationWarning, match=rf"{old} is deprecated: import from {new}"):
        mod = importlib.import_module(old)
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{old} lost {missing}"
    for n in names:
        where = ELSEWHERE.get(n, new)
        assert getattr(mod, n) is getattr(importlib.import_module(where), n), f"{old}.{n} is not {where}.{n}"


def _subparsers():
    from gantrylab.app.cli import build_parser

    parser = build_parser()
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_every_command_and_option_is_there():
    sub = _subparsers()
    assert set(CLI) <= set(sub), f"missing commands: {set(CLI) - set(sub)}"
    for name, options in CLI.items():
        have = {o for a in sub[name]._actions for o in a.option_strings} | {
            a.dest for a in sub[name]._actions if not a.option_strings
        }
        missing = [o for o in options if o not in have]
        assert not missing, f"gantrylab {name} lost {missing}"


def test_the_package_imports_no_alias():
    """Importing every layer gives no DeprecationWarning: package code never uses an old path."""
    code = (
        "import warnings; warnings.simplefilter('error', DeprecationWarning); "
        "import gantrylab, gantrylab.app.cli, gantrylab.app.report.stages, gantrylab.app.jobs.sweep, "
        "gantrylab.studies.compare, gantrylab.studies.sweep, gantrylab.studies.crosscheck, gantrylab.fast"
    )
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        importlib.import_module("gantrylab.app.cli")


#: Every public name each module of the previous release defined (``tests/old_public_names.json``,
#: written from its sources; names imported there from elsewhere are not listed, and the compare
#: registry's ``NotAvailable``/``availability`` are removed, see CHANGELOG.md).
OLD_NAMES = json.loads((Path(__file__).with_name("old_public_names.json")).read_text())


@pytest.mark.parametrize("old", sorted(OLD_NAMES))
def test_every_name_of_the_previous_release_is_still_there(old):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = importlib.import_module(old)
    missing = [n for n in OLD_NAMES[old] if not hasattr(mod, n)]
    assert not missing, f"{old} lost {missing}"


def test_time_optimal_move_keeps_its_fields_and_verify_keyword():
    import dataclasses

    from gantrylab.control.optimal import TimeOptimalMove, time_optimal_move

    assert [f.name for f in dataclasses.fields(TimeOptimalMove)] == [
        "d",
        "T",
        "force",
        "h",
        "states",
        "verification",
        "solver",
    ]
    from gantrylab.model.numeric import crane_model
    from gantrylab.params import preset

    with pytest.warns(DeprecationWarning, match="verify_move"):
        with pytest.raises(Exception, match="forced crane"):  # the warning comes before any work
            time_optimal_move(crane_model(preset("paper"), "free"), 0.5, verify=True)


def test_python_m_gantrylab_sweep_still_runs_and_says_it_is_deprecated():
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "gantrylab.sweep", "--help"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0 and "--scheduler" in proc.stdout
    assert "deprecated; use 'gantrylab sweep'" in proc.stderr and "Traceback" not in proc.stderr
