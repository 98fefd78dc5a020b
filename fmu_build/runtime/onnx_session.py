"""One onnxruntime session per FMU instance: CPU, single-threaded (a co-simulation host runs
many FMUs side by side; a thread pool per instance would only contend)."""

from __future__ import annotations

import os

from .slave_base import printf_safe


class ModelResourceError(RuntimeError):
    """The FMU's ONNX resource is missing, unreadable or not a model onnxruntime can run."""


def session_or_reason(resources: str, file_name: str):
    """(session, None), or (None, why) when the model cannot be loaded.

    A slave keeps the reason and refuses to initialise and to step with it, rather than failing
    fmi2Instantiate: libcosim and ecos crash on a NULL instance (measured).
    """
    try:
        return open_session(resources, file_name), None
    except ModelResourceError as error:
        return None, str(error)


def open_session(resources: str, file_name: str):
    """An inference session on ``resources/file_name``.

    Raises :class:`ModelResourceError` when onnxruntime is not installed or the file is missing
    or corrupted. The text carries no '%' (C hosts format log messages with printf).
    """
    path = os.path.join(resources, file_name)
    try:
        import onnxruntime  # imported here: plant FMUs run on hosts without onnxruntime
    except ImportError as error:
        raise ModelResourceError(f"this surrogate FMU needs the Python package onnxruntime on "
                                 f"the host: {error}") from None
    if not os.path.isfile(path):
        raise ModelResourceError(f"the FMU's model resource resources/{file_name} is missing")
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    try:
        return onnxruntime.InferenceSession(path, options, providers=["CPUExecutionProvider"])
    except Exception as error:  # noqa: BLE001 - onnxruntime raises its own exception types
        raise ModelResourceError(printf_safe(f"the FMU's model resource resources/{file_name} "
                                             f"is not a valid ONNX model: {error}")) from None
