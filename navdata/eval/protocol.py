"""The framed binary pipe protocol between the harness and a sandboxed policy worker.

Every message is one frame::

    b"NDP1" | u32 header_len | u32 payload_len | header (UTF-8 JSON object) | payload

(little-endian lengths). The header says what the payload is; payloads are raw
little-endian float32 arrays, concatenated in the order the header lists them
(``"arrays": [[name, shape], ...]``). Nothing on either side is ever pickled:
what comes back from a submission is parsed as JSON and `numpy.frombuffer`, and
its size is checked against the header before it is read.

Messages, harness → worker: ``reset`` (``env_ids`` list), ``act`` (``state``,
``scan`` arrays), ``close``. Worker → harness: ``hello`` (once, before the
submission is imported: pid, network isolation), ``ready`` (after the policy was
built), ``ok`` (reset done), ``action`` (one ``(N, 2)`` float32 array) or
``error`` (``message``).
"""

from __future__ import annotations

import json
import os
import select
import struct
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

MAGIC = b"NDP1"
_PREFIX = struct.Struct("<4sII")
MAX_HEADER_BYTES = 1 << 20
"""Largest JSON header accepted [bytes]."""


class ProtocolError(RuntimeError):
    """A malformed frame, a closed pipe or a timeout (one-line message)."""


class PipeTimeout(ProtocolError):
    """No complete frame arrived before the deadline."""


class PayloadTooLarge(ProtocolError):
    """A frame announced a bigger payload than allowed (`header` is what it said)."""

    def __init__(self, message: str, header: dict[str, Any], size: int = 0) -> None:
        super().__init__(message)
        self.header = header
        self.size = size
        """The payload size the frame announced [bytes]."""


def clean_text(text: object, limit: int = 300) -> str:
    """`text` made safe to log, print and store: valid UTF-8 (lone surrogates become
    U+FFFD), control and format characters (terminal escapes, carriage returns, newlines,
    bidi overrides) escaped as ``\\xNN``/``\\uNNNN``, at most `limit` characters. Every
    string a worker sends goes through it before the harness logs or records it."""
    import unicodedata

    out = []
    n = 0
    for c in str(text):
        o = ord(c)
        if 0xD800 <= o <= 0xDFFF:
            c = "\ufffd"
        elif unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp", "Co", "Cn"):
            c = f"\\x{o:02x}" if o < 0x100 else f"\\u{o:04x}" if o < 0x10000 else f"\\U{o:08x}"
        out.append(c)
        n += len(c)
        if n >= limit:
            break
    return "".join(out)[:limit]


def encode_frame(header: Mapping[str, Any], arrays: Sequence[tuple[str, np.ndarray]] = ()) -> bytes:
    """One frame: `header` plus float32 `arrays` (listed in the header as name, shape)."""
    h = dict(header)
    parts = []
    if arrays:
        h["arrays"] = [[name, list(np.shape(a))] for name, a in arrays]
        parts = [np.ascontiguousarray(a, dtype="<f4").tobytes() for _, a in arrays]
    hb = json.dumps(h, separators=(",", ":"), allow_nan=False).encode()
    payload = b"".join(parts)
    return _PREFIX.pack(MAGIC, len(hb), len(payload)) + hb + payload


def write_frame(fd: int, frame: bytes, *, deadline: float | None = None) -> None:
    """Write a whole frame; with a deadline the fd must be non-blocking (`os.set_blocking`)."""
    view = memoryview(frame)
    while view:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0:
                raise PipeTimeout("timed out writing to the worker")
            _, ready, _ = select.select([], [fd], [], wait)
            if not ready:
                raise PipeTimeout("timed out writing to the worker")
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            continue
        view = view[n:]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    chunks = []
    remaining = n
    while remaining:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0:
                raise PipeTimeout("timed out waiting for the worker")
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                raise PipeTimeout("timed out waiting for the worker")
        chunk = os.read(fd, min(remaining, 1 << 20))
        if not chunk:
            raise ProtocolError("pipe closed (worker exited)")
        chunks.append(chunk)
        remaining -= len(chunk)
    return b"".join(chunks)


MAX_DEPTH = 8
"""Deepest nesting of lists/objects accepted in a header."""
MAX_NUMBER_CHARS = 40
"""Longest number literal accepted in a header [characters]."""


def _number(text: str) -> Any:
    if len(text) > MAX_NUMBER_CHARS:
        raise ProtocolError(f"frame header has a {len(text)}-character number")
    return float(text) if any(c in text for c in ".eE") else int(text)


def _no_constant(text: str) -> Any:
    raise ProtocolError(f"frame header has a non-finite number ({text})")


def _depth(obj: Any, limit: int = MAX_DEPTH) -> None:
    if limit < 0:
        raise ProtocolError(f"frame header is nested deeper than {MAX_DEPTH} levels")
    if isinstance(obj, dict):
        for v in obj.values():
            _depth(v, limit - 1)
    elif isinstance(obj, list):
        for v in obj:
            _depth(v, limit - 1)


def parse_header(raw: bytes) -> dict[str, Any]:
    """A frame header, parsed with bounded depth and number length (`ProtocolError`)."""
    try:
        header = json.loads(raw.decode(), parse_int=_number, parse_float=_number,
                            parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError, ValueError):
        raise ProtocolError("frame header is not valid JSON") from None
    if not isinstance(header, dict):
        raise ProtocolError("frame header is not a JSON object")
    _depth(header)
    return header


def read_frame(
    fd: int, *, deadline: float | None = None, max_payload: int = 1 << 30,
    max_header: int = MAX_HEADER_BYTES,
) -> tuple[dict[str, Any], bytes]:
    """Read one frame; return (header, payload). Validates magic, sizes, header depth and
    number lengths before reading on (everything wrong is a `ProtocolError`)."""
    magic, hlen, plen = _PREFIX.unpack(_read_exact(fd, _PREFIX.size, deadline))
    if magic != MAGIC:
        raise ProtocolError(f"bad frame magic {magic!r}")
    if hlen > max_header:
        raise ProtocolError(f"frame header too large ({hlen} bytes, at most {max_header})")
    header = parse_header(_read_exact(fd, hlen, deadline))
    if plen > max_payload:
        raise PayloadTooLarge(
            f"frame payload too large ({plen} bytes, at most {max_payload})", header, plen
        )
    payload = _read_exact(fd, plen, deadline) if plen else b""
    return header, payload


def decode_arrays(header: Mapping[str, Any], payload: bytes) -> dict[str, np.ndarray]:
    """The float32 arrays a frame carries, checked against the header's shapes."""
    spec = header.get("arrays", [])
    out: dict[str, np.ndarray] = {}
    offset = 0
    try:
        for name, shape in spec:
            shape = tuple(int(s) for s in shape)
            if any(s < 0 for s in shape):
                raise ProtocolError(f"negative shape {shape} for array {name!r}")
            size = int(np.prod(shape, dtype=np.int64)) * 4
            if offset + size > len(payload):
                raise ProtocolError(f"payload too short for array {name!r} of shape {shape}")
            out[str(name)] = np.frombuffer(payload, "<f4", size // 4, offset).reshape(shape)
            offset += size
    except (TypeError, ValueError):
        raise ProtocolError("frame header has a malformed 'arrays' list") from None
    if offset != len(payload):
        raise ProtocolError(f"payload has {len(payload) - offset} unexpected trailing bytes")
    return out
