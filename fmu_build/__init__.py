"""Building FMI 2.0 co-simulation FMUs (pythonfmu runtime) of plants and surrogates."""
