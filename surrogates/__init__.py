"""Trained surrogates of the plants: datasets, identifiers and ONNX export."""
