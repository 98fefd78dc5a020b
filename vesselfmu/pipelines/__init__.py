"""The jobs users run, on top of everything else: the main job (``vesselfmu run``), the
validation of a surrogate FMU against its plant FMU (``vesselfmu validate``) and the captive
(PMM) job of seed 001."""
