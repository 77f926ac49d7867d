#!/usr/bin/env python3
"""The reference runtime's side of benches/hands.rs: each MediaPipe hand model run by
ai-edge-litert (`pip install ai-edge-litert`) with 1 thread, on the same kind of input, timed as
criterion reports it (median of per-call times over batches). Usage:

    python3 crates/stereotype-detect/benches/hands_litert.py [MODELS_DIR]

Prints one line per model: median and min milliseconds per call, with and without the XNNPACK
delegate (the default build applies XNNPACK; `experimental_op_resolver_type` selects the
builtin reference kernels).
"""
import os
import sys
import time

import numpy as np
from ai_edge_litert.interpreter import Interpreter, OpResolverType

d = sys.argv[1] if len(sys.argv) > 1 else os.environ.get(
    "STEREOTYPE_MODELS",
    os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "stereotype/models"))

rng = np.random.default_rng(7)
for name, side in [("hand_landmark_lite", 224), ("hand_landmark_full", 224),
                   ("palm_detection_lite", 192), ("palm_detection_full", 192)]:
    x = rng.random((1, side, side, 3), dtype=np.float32)
    for label, resolver in [("xnnpack", OpResolverType.AUTO),
                            ("builtin", OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)]:
        it = Interpreter(model_path=os.path.join(d, name + ".tflite"), num_threads=1,
                         experimental_op_resolver_type=resolver)
        it.allocate_tensors()
        inp = it.get_input_details()[0]["index"]
        it.set_tensor(inp, x)
        for _ in range(10):
            it.invoke()
        times = []
        t_end = time.perf_counter() + 3.0
        while time.perf_counter() < t_end:
            t0 = time.perf_counter()
            for _ in range(5):
                it.invoke()
            times.append((time.perf_counter() - t0) / 5)
        times.sort()
        print(f"{name:22s} {label:8s} median {1e3 * times[len(times) // 2]:7.2f} ms   "
              f"min {1e3 * times[0]:7.2f} ms   ({5 * len(times)} calls)")
