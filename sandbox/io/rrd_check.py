"""Every arrow payload of an ``.rrd`` file read by pyarrow before rerun's reader sees the file.

rerun 0.41's reader panics on some damaged arrow schemas (``arrow_ipc::convert::get_data_type``, in a
worker thread, which aborts the whole process: ``laneless inspect`` of a file with a flipped bit died of
SIGABRT in about 1 of 200 such files, ``scripts/fuzz.py --seed 11``). pyarrow verifies an IPC message's
flatbuffers and raises instead. So :func:`damaged_payloads` walks the file's messages (the framing
:func:`sandbox.io.rrd.salvage_length` walks), decodes each arrow message's envelope (a protobuf:
field 2 the compression, 3 the uncompressed size, 4 the encoding, 5 the payload), decompresses an LZ4
payload (``lz4_raw``: a raw LZ4 block) and reads its IPC stream with pyarrow, and names those pyarrow cannot
read; :class:`sandbox.io.rrd.RrdStore` refuses such a file (a clear error, exit 2) before rerun's reader sees it.
A message whose envelope it cannot decode is left to rerun's reader (which raises on it). On flipped copies of a
0.4 MB and a 30 MB recording (1 to 20 bits each, 860 copies), every copy that aborted rerun's reader had a payload
named here. Not every such file would abort, or fail: rerun's reader skips some damaged chunks and reads the rest
(3 of 60 flipped copies of the 30 MB file); those are refused too (the rerun viewer still opens them). Leaving the
damaged messages out and reading the rest was tried and is not safe: rerun's reader then got further into the
other damage and aborted on 3 of 400 copies whose whole read had only raised.

Costs about 5 ms a MB of recording (pyarrow's reads are zero-copy).
"""

from __future__ import annotations

import struct

__all__ = ["damaged_payloads"]

_FILE_HEADER, _MSG_HEADER = 12, 16
_KIND_END, _KIND_ARROW = 0, 2
_LZ4, _ARROW_IPC = 2, 1
#: An LZ4 block expands at most about 255 times: a larger uncompressed size is a damaged field.
_LZ4_MAX_RATIO = 256


def _varint(b: bytes, i: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        c = b[i]
        i += 1
        out |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return out, i
        if shift > 63:
            raise ValueError("varint too long")


def _envelope(b: bytes) -> dict | None:
    """The protobuf's varint and length-delimited fields by number (None: not decodable as such)."""
    out: dict[int, object] = {}
    i = 0
    try:
        while i < len(b):
            key, i = _varint(b, i)
            field, wire = key >> 3, key & 7
            if wire == 0:
                out[field], i = _varint(b, i)
            elif wire == 2:
                n, i = _varint(b, i)
                if i + n > len(b):
                    return None
                out[field] = b[i:i + n]
                i += n
            else:
                return None
    except (IndexError, ValueError):
        return None
    return out


def damaged_payloads(data: bytes, end: int) -> list[tuple[int, int, int, str]]:
    """The arrow messages in ``data[:end]`` whose payload pyarrow cannot read: (index, byte offset, length with
    its header, why) each; those it could not decode are left to rerun's reader."""
    import pyarrow as pa

    out = []
    pos, index = _FILE_HEADER, 0
    while pos + _MSG_HEADER <= end:
        kind, length = struct.unpack_from("<QQ", data, pos)
        body = pos + _MSG_HEADER
        if kind == _KIND_END or body + length > end:
            break
        if kind == _KIND_ARROW:
            env = _envelope(data[body:body + length])
            payload = env.get(5) if env is not None else None
            if isinstance(payload, bytes) and env.get(4, _ARROW_IPC) == _ARROW_IPC:
                why = _unreadable(pa, payload, env)
                if why is not None:
                    out.append((index, pos, _MSG_HEADER + length, why))
        pos = body + length
        index += 1
    return out


def _unreadable(pa, payload: bytes, env: dict) -> str | None:
    try:
        if env.get(2) == _LZ4:
            size = env.get(3)
            if not isinstance(size, int) or size > _LZ4_MAX_RATIO * len(payload) + 64:
                return f"an uncompressed size of {size} for {len(payload)} compressed bytes"
            raw = pa.decompress(payload, decompressed_size=size, codec="lz4_raw")
        else:
            raw = pa.py_buffer(payload)
        pa.ipc.open_stream(raw).read_all()
    except Exception as exc:  # (pyarrow's ArrowInvalid, OSError, ...: every way it refuses a payload)
        return f"{type(exc).__name__}: {str(exc).splitlines()[0][:160] if str(exc) else 'no detail'}"
    return None
