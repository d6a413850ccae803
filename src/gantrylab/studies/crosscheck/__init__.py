"""Independent cross-check of the crane model in MuJoCo.

The paper validates its Lagrangian model against a CAD multibody simulation;
this package does the same with MuJoCo: the crane as solids
(:mod:`~gantrylab.studies.crosscheck.parts`), an MJCF generated from
:class:`~gantrylab.params.CraneParams` (:mod:`~gantrylab.studies.crosscheck.mjcf`),
the free, open-loop and closed-loop runs on both sides and their comparison
(:mod:`~gantrylab.studies.crosscheck.runs`).  The job that writes the files and
figures is :func:`gantrylab.app.jobs.crosscheck.run_crosscheck`.

Importing it imports neither MuJoCo nor matplotlib; MuJoCo is loaded when a
model is compiled or run.

>>> from gantrylab import CraneParams
>>> from gantrylab.studies.crosscheck import crosscheck
>>> r = crosscheck(CraneParams.preset("paper"), "free", t_end=1.0)   # doctest: +SKIP
>>> r.convergence_ratio                                             # doctest: +SKIP
16.2...
"""

from gantrylab.studies.crosscheck.mjcf import (
    DEFAULT_TIMESTEP,
    HINGE_AXIS,
    check_timestep,
    mjcf_xml,
    mujoco_model,
    state_from_mujoco,
    state_to_mujoco,
    write_mjcf,
)
from gantrylab.studies.crosscheck.parts import (
    MATERIALS,
    Block,
    CraneParts,
    Rod,
    Sphere,
    params_from_parts,
    parts_from_params,
)
from gantrylab.studies.crosscheck.runs import (
    PAPER_OPEN_LOOP_FORCE,
    REFERENCE_ATOL,
    REFERENCE_RTOL,
    RUNS,
    Comparison,
    CrosscheckRun,
    DemoController,
    PiecewiseConstantForce,
    RunSetup,
    Trajectory,
    compare,
    crosscheck,
    mujoco_response,
    reference_response,
    run_setup,
)

__all__ = [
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
]
