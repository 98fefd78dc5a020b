"""The jobs' defaults that the command line shows in its options: here, in a module that imports
nothing, so that building the parser (``vesselfmu --help``, ``vesselfmu plants``, an argument
error) imports none of the jobs, nor what they import (torch, onnx, matplotlib, Dask). The jobs
whose functions default to them take them from here (``main_job.DEFAULT_OUTPUT`` is
:data:`RUN_DEFAULT_OUTPUT`)."""

DEFAULT_PLANT = "tanker"  # the main job's plant, and that of a recipe trained without --plant
RUN_DEFAULT_OUTPUT = "vesselfmu-out"
VALIDATE_DEFAULT_OUTPUT = "vesselfmu-validate"
CAMPAIGN_DEFAULT_OUTPUT = "vesselfmu-campaign"
