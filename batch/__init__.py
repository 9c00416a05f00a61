"""Batch benchmarks: an experiment of maps x robots x planners x seeds, run on this machine or a Dask cluster,
into OMPL's benchmark log and database, with a summary and plots.

``load_experiment`` reads and checks an experiment (experiment.py);
``run_experiment`` runs it (run.py) and writes its results (outputs.py, plots.py).
Depends on ``wheelplan.planner`` and ``wheelplan.maps`` (and ``wheelplan.api.documents`` for --keep-paths).
"""

from wheelplan.batch.experiment import Experiment, ExperimentError, PlannerConfig, load_experiment
from wheelplan.batch.run import run_experiment

__all__ = ["Experiment", "ExperimentError", "PlannerConfig", "load_experiment", "run_experiment"]
