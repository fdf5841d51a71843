#!/usr/bin/env python3
"""Reads qlmpvic weights saved as safetensors with Python's safetensors and NumPy.

  weights_check.py IN OUT    checks the tensors' shapes (each network's layers chain,
                             the optimizer moments match their network's parameters),
                             runs a forward pass of the actor, the critic and ensemble
                             member 0 on fixed inputs, and writes the tensors and
                             metadata back to OUT with safetensors.numpy.save_file.

Prints one JSON line: the forward outputs and the tensor count. Exit status 1 with a
message when a check fails.
"""
import json
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import save_file

ACT = {"identity": lambda x: x, "relu": lambda x: np.maximum(x, 0.0), "tanh": np.tanh}
INPUTS = {"actor": [0.1, -0.2, 0.3], "critic": [0.1, -0.2, 0.3, 0.4, -0.5], "ensemble.0": [0.1, -0.2, 0.3, 0.4, -0.5]}


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def forward(tensors, meta, net, x):
    acts = meta[f"{net}.activations"].split(",")
    y = np.asarray(x, dtype=np.float32)
    params = 0
    for l, a in enumerate(acts):
        w, b = tensors[f"{net}.layers.{l}.weight"], tensors[f"{net}.layers.{l}.bias"]
        if w.dtype != np.float32 or w.ndim != 2 or w.shape[1] != y.shape[0] or b.shape != (w.shape[0],):
            fail(f"{net} layer {l}: weight {w.dtype} {w.shape}, bias {b.shape}, input {y.shape}")
        y = ACT[a](y @ w.T + b)
        params += w.size + b.size
    return y, params


def main(src, dst):
    with safe_open(src, framework="np") as f:
        meta = f.metadata()
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    if meta.get("format") != "qlmpvic-weights":
        fail(f"metadata format {meta.get('format')!r}")
    out = {"tensors": len(tensors)}
    for net, x in INPUTS.items():
        y, params = forward(tensors, meta, net, x)
        out[net] = [float(v) for v in y]
        m = f"optimizer.{net}.m"
        if m in tensors and tensors[m].shape != (params,):
            fail(f"{m} has shape {tensors[m].shape}, the network has {params} parameters")
    for norm in ["ensemble.input_norm", "ensemble.output_norm"]:
        if tensors[f"{norm}.mean"].dtype != np.float64 or tensors[f"{norm}.count"].shape != (1,):
            fail(f"{norm}: mean {tensors[norm + '.mean'].dtype}, count {tensors[norm + '.count'].shape}")
    save_file(tensors, dst, metadata=meta)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
