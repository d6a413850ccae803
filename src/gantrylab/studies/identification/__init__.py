"""Parameter identification from logged experiments, validation metrics and experiment design.

- :mod:`.plant`: the crane as a parameter vector, with the parameter Jacobians generated from the model.
- :mod:`.shooting`: segments integrated together, with their sensitivities.
- :mod:`.fit`: output-error fit by multiple shooting, standard errors and correlations.
- :mod:`.metrics`: validation metrics of a model against held-out experiments.
- :mod:`.design`: excitation signals and the standard errors they promise.
- :mod:`.logs`: reading logs (CSV, Parquet) with a column mapping.
- :mod:`.synth`: logs synthesised from a known crane through sensor models.
"""

from gantrylab.studies.identification.experiment import Experiment
from gantrylab.studies.identification.fit import FitResult, fit
from gantrylab.studies.identification.plant import IdPlant, plant_for

__all__ = ["Experiment", "FitResult", "IdPlant", "fit", "plant_for"]
