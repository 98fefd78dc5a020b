"""One onnxruntime session per FMU instance: CPU, single-threaded (a co-simulation host runs
many FMUs side by side; a thread pool per instance would only contend)."""

from __future__ import annotations

import os


def open_session(resources: str, file_name: str):
    """An inference session on ``resources/file_name``."""
    import onnxruntime  # imported here: plant FMUs run on hosts without onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    return onnxruntime.InferenceSession(os.path.join(resources, file_name), options,
                                        providers=["CPUExecutionProvider"])
