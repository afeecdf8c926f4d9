"""Loads a hemibake safetensors form-factor file with numpy alone.

    hemibake form-factors scene.glb -o ff.safetensors --ff-format safetensors
    python3 examples/load_form_factors.py ff.safetensors

(With the `safetensors` package, `safetensors.numpy.load_file(path)` gives the same arrays.)
"""
import json
import struct
import sys

import numpy as np

DTYPES = {"U64": "<u8", "U32": "<u4", "F32": "<f4", "F64": "<f8"}


def load(path):
    """Returns ({name: array}, metadata) of a safetensors file."""
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        data = f.read()
    meta = header.pop("__metadata__", {})
    tensors = {}
    for name, t in header.items():
        begin, end = t["data_offsets"]
        array = np.frombuffer(data[begin:end], dtype=DTYPES[t["dtype"]])
        tensors[name] = array.reshape(t["shape"])
    return tensors, meta


if __name__ == "__main__":
    t, meta = load(sys.argv[1])
    if meta.get("format") == "csr":
        offsets, columns, values = t["row_offsets"], t["columns"], t["values"]
        patches = json.loads(meta["patches"])
        starts = offsets[:-1].astype(np.int64)
        rows = np.add.reduceat(values, starts) if len(values) else np.zeros(len(starts))
        rows[offsets[:-1] == offsets[1:]] = 0.0  # empty rows
        print(f"{len(patches)} elements ({meta['method']}, N = {meta['resolution']}), "
              f"{len(values)} form factors, row sums in [{rows.min():.4f}, {rows.max():.4f}]")
        # F(i -> j) for i = 0: columns[offsets[0]:offsets[1]], values[offsets[0]:offsets[1]];
        # scipy.sparse.csr_matrix((values, columns, offsets)) builds the sparse matrix.
        assert rows.max() <= 1.0 + 1e-6 and len(patches) == len(offsets) - 1
    else:
        surfaces = [s["node"] for s in json.loads(meta["surfaces"])]
        matrix = t["matrix"]
        print(f"{len(surfaces)} nodes {surfaces}, row sums {np.round(matrix.sum(axis=1), 4)}")
        assert matrix.shape == (len(surfaces), len(surfaces))
