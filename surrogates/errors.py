"""The surrogates' own errors, importable without what raises them (the command line catches
them without importing the training)."""


class UnfitModelError(RuntimeError):
    """A trained model refused for export: its free run diverged or a metric is not finite."""
