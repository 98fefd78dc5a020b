"""Validation harness: scenarios flown on FMUs through fmpy, manoeuvre metrics, IMO criteria,
reports."""
