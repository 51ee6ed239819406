"""The bounds of a single value that a script makes or the blackboard holds.

Integers are 64-bit, as BehaviorTree.CPP's ``int64_t`` entries are; strings are at most
``MAX_STRING_CHARS`` characters. Without them a script (``s := s .. s`` a few dozen times, a
literal of thousands of digits) could exhaust memory or make the run's JSON unwritable.
"""

from __future__ import annotations

from typing import Any

INT64_MIN = -(2 ** 63)
INT64_MAX = 2 ** 63 - 1
MAX_STRING_CHARS = 1 << 20  # 1 MiB of characters: far above any key, label or reason


def problem(value: Any) -> str:
    """Why ``value`` is out of bounds, or "" when it is within them."""
    if isinstance(value, int) and not isinstance(value, bool):
        if not INT64_MIN <= value <= INT64_MAX:
            return (f"an integer of {value.bit_length()} bits is outside the 64-bit range "
                    f"[{INT64_MIN}, {INT64_MAX}]")
    elif isinstance(value, str) and len(value) > MAX_STRING_CHARS:
        return (f"a string of {len(value)} characters is too long: the limit is "
                f"{MAX_STRING_CHARS} characters")
    return ""
