"""Blackboard values as BT.CPP sends them: ``ExportBlackboardToJSON`` packed by nlohmann's
``to_msgpack``.

BT.CPP keeps every integral value (bools too) as int64 and every floating one as double; it
exports strings, numbers and vectors of them, and ``null`` for anything else (a matrix, a
dict, an entry declared by a port but not yet written). nlohmann packs an object with its keys
sorted, an integer in its smallest form, and a double as float32 whenever that is exact.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np


def exported(value: Any) -> Any:
    """``value`` as BT.CPP's JsonExporter sees it: int, float, str, a list of them, or None."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) and value and all(
            isinstance(item, (int, float, str)) for item in value):
        return [exported(item) for item in value]
    return None


def pack(value: Any) -> bytes:
    """nlohmann::json::to_msgpack of ``value`` (dict, list, str, int, float, None)."""
    out = bytearray()
    _pack(value, out)
    return bytes(out)


def _pack(value: Any, out: bytearray) -> None:
    if value is None:
        out.append(0xC0)
    elif isinstance(value, bool):
        out.append(0xC3 if value else 0xC2)
    elif isinstance(value, int):
        _pack_int(value, out)
    elif isinstance(value, float):
        _pack_float(value, out)
    elif isinstance(value, str):
        _pack_str(value.encode(), out)
    elif isinstance(value, Mapping):
        _pack_length(len(value), out, fix=0x80, codes=(0xDE, 0xDF))
        for key in sorted(value, key=lambda k: str(k).encode()):
            _pack_str(str(key).encode(), out)
            _pack(value[key], out)
    elif isinstance(value, (list, tuple)):
        _pack_length(len(value), out, fix=0x90, codes=(0xDC, 0xDD))
        for item in value:
            _pack(item, out)
    else:
        raise TypeError(f"cannot pack {type(value).__name__}")


def _pack_int(value: int, out: bytearray) -> None:
    if value >= 0:
        for limit, code, fmt in ((0x7F, None, ""), (0xFF, 0xCC, ">B"), (0xFFFF, 0xCD, ">H"),
                                 (0xFFFF_FFFF, 0xCE, ">I")):
            if value <= limit:
                if code is None:
                    out.append(value)
                else:
                    out.append(code)
                    out += struct.pack(fmt, value)
                return
        out.append(0xCF)
        out += struct.pack(">Q", value)
        return
    if value >= -32:
        out += struct.pack(">b", value)
        return
    for low, code, fmt in ((-0x80, 0xD0, ">b"), (-0x8000, 0xD1, ">h"),
                           (-0x8000_0000, 0xD2, ">i")):
        if value >= low:
            out.append(code)
            out += struct.pack(fmt, value)
            return
    out.append(0xD3)
    out += struct.pack(">q", value)


def _pack_float(value: float, out: bytearray) -> None:
    if not math.isfinite(value):
        out.append(0xCA)
        out += struct.pack(">f", value)
        return
    try:
        single = struct.unpack(">f", struct.pack(">f", value))[0]
    except OverflowError:
        single = None
    if single == value:
        out.append(0xCA)
        out += struct.pack(">f", value)
    else:
        out.append(0xCB)
        out += struct.pack(">d", value)


def _pack_str(data: bytes, out: bytearray) -> None:
    size = len(data)
    if size <= 31:
        out.append(0xA0 | size)
    elif size <= 0xFF:
        out += bytes((0xD9, size))
    elif size <= 0xFFFF:
        out.append(0xDA)
        out += struct.pack(">H", size)
    else:
        out.append(0xDB)
        out += struct.pack(">I", size)
    out += data


def _pack_length(size: int, out: bytearray, *, fix: int, codes: tuple[int, int]) -> None:
    if size <= 15:
        out.append(fix | size)
    elif size <= 0xFFFF:
        out.append(codes[0])
        out += struct.pack(">H", size)
    else:
        out.append(codes[1])
        out += struct.pack(">I", size)
