"""FMI 2.0 FMUs of the cranes: C code generated from the symbolic model, compiled with the machine's compiler.

:func:`~gantrylab.interop.fmu.spec.fmu_model` reads a crane into the FMU's
variables and expressions; :func:`~gantrylab.interop.fmu.build.export_fmu`
generates the C code (:mod:`~gantrylab.interop.fmu.ccode`) and the model
description (:mod:`~gantrylab.interop.fmu.xml`), compiles and zips them.
"""

from gantrylab.interop.fmu.build import FmuBuild, export_fmu
from gantrylab.interop.fmu.spec import FmuModel, Variable, fmu_model

__all__ = ["FmuBuild", "FmuModel", "Variable", "export_fmu", "fmu_model"]
