"""What every FMU carries and runs: the variable tables, the generic slaves (one per model
kind: plant, surrogate, captive model), the onnxruntime session and the native C slave.

This package is copied into each pythonfmu FMU under a package name unique to that FMU; its
modules import only each other (relatively), the standard library, numpy, pythonfmu and, for
surrogates, onnxruntime. The build-time code in :mod:`vesselfmu.fmu_build` reads it and never
the other way round.
"""
