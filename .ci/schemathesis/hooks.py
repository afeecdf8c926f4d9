"""glTF request bodies for schemathesis: real scenes, and damaged copies of them.

SCHEMATHESIS_HOOKS=hooks (with this folder on PYTHONPATH) registers one strategy for each
media type that POST /v1/jobs accepts. HEMIBAKE_SCENES names a folder of .glb files (CI
writes the canonical scenes there with `cargo run --example scenes`); each is sent as it is,
and also as a .gltf whose buffer is a base64 data: URI. Damaged copies are truncated, have
bytes overwritten, or have their JSON chunk cut or garbled: the server must answer each with a
4xx naming what is wrong, and live.
"""

import base64
import json
import os
import struct
from pathlib import Path

import schemathesis
from hypothesis import strategies as st


def glb_chunks(glb: bytes):
    """(JSON document, BIN chunk) of a GLB."""
    (json_len,) = struct.unpack_from("<I", glb, 12)
    doc = json.loads(glb[20 : 20 + json_len])
    rest = glb[20 + json_len :]
    binary = b""
    if len(rest) >= 8:
        (bin_len,) = struct.unpack_from("<I", rest, 0)
        binary = rest[8 : 8 + bin_len]
    return doc, binary


def as_gltf(glb: bytes) -> bytes:
    """The same scene as a .gltf with its buffer embedded as a data: URI."""
    doc, binary = glb_chunks(glb)
    if doc.get("buffers"):
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
            binary
        ).decode()
    return json.dumps(doc).encode()


folder = Path(os.environ.get("HEMIBAKE_SCENES", "target/ci-bakes"))
# The small scenes only: a fuzzer's accepted jobs should not queue minutes of solving.
GLBS = [
    p.read_bytes()
    for p in sorted(folder.glob("*.glb"))
    if not p.name.endswith(".baked.glb") and p.stat().st_size < 64_000
]
if not GLBS:
    raise SystemExit(f"hooks.py: no scenes in {folder} (set HEMIBAKE_SCENES)")
GLTFS = [as_gltf(g) for g in GLBS]


def damage(data: bytes, how: int, at: int, value: int) -> bytes:
    n = len(data)
    at %= max(n, 1)
    if how == 0:  # truncated
        return data[:at]
    if how == 1:  # one byte overwritten
        return data[:at] + bytes([value % 256]) + data[at + 1 :]
    if how == 2:  # a run of bytes overwritten
        return data[:at] + bytes([value % 256]) * 16 + data[at + 16 :]
    if how == 3:  # a length field of the GLB header or a chunk made huge
        b = bytearray(data)
        if n >= 20:
            struct.pack_into("<I", b, [8, 12][value % 2], 0xFFFFFFF0)
        return bytes(b)
    return data + data[: at]  # trailing garbage


def damaged(samples):
    return st.builds(
        damage,
        st.sampled_from(samples),
        st.integers(0, 4),
        st.integers(0, 1 << 20),
        st.integers(0, 255),
    )


def garbled_json(samples):
    """JSON documents with one member replaced by an arbitrary JSON value."""

    def replace(doc_bytes, path, value):
        doc = json.loads(doc_bytes)
        keys = ["accessors", "bufferViews", "meshes", "nodes", "materials", "scenes", "buffers"]
        key = keys[path % len(keys)]
        if isinstance(doc.get(key), list) and doc[key]:
            item = doc[key][path % len(doc[key])]
            if isinstance(item, dict) and item:
                member = sorted(item)[path % len(item)]
                item[member] = value
        return json.dumps(doc).encode()

    values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
        max_leaves=5,
    )
    return st.builds(replace, st.sampled_from(samples), st.integers(0, 1000), values)


schemathesis.openapi.media_type(
    "model/gltf-binary", st.sampled_from(GLBS) | damaged(GLBS)
)
schemathesis.openapi.media_type(
    "model/gltf+json", st.sampled_from(GLTFS) | damaged(GLTFS) | garbled_json(GLTFS)
)
