"""Named layouts of flat arrays: log rows, memory vectors, scratch rows.

A layout is a tuple of ``(name, size)`` groups laid end to end; a size is a
key of the system's sizes (``"N"`` joints, ``"M"`` tendons, ``"S"`` =
N(N+1)/2 stiffness entries, ``"1"``) or a fixed count (``"2"``, ``"4"``, or
an int). The compiled kernels read the first index of every group from
integer fields of their parameter tuples (``o_<name>``, ``m_<name>``), so a
group is declared once, here or in the module that owns it, and every index
follows. The scratch rows become compile-time constants of the kernels, so
the kernel cache must follow this file as if it held an ``@jit``.
"""

from __future__ import annotations

import collections

__all__ = ["expand", "group_size", "offsets", "sizes_of", "total"]


def sizes_of(N: int, M: int) -> dict[str, int]:
    """The size keys of a system of N joints and M tendons."""
    return {"N": N, "M": M, "S": N * (N + 1) // 2, "1": 1}


def group_size(size: str | int, sizes: dict[str, int]) -> int:
    """Length of one group: a size key, a digit string or an int."""
    if isinstance(size, int):
        return size
    return sizes[size] if size in sizes else int(size)


def offsets(groups, sizes: dict[str, int]) -> dict[str, int]:
    """First index of each group, in order (``{name: offset}``)."""
    out: dict[str, int] = {}
    o = 0
    for name, size, *_ in groups:
        out[name] = o
        o += group_size(size, sizes)
    return out


def total(groups, sizes: dict[str, int]) -> int:
    """Length of the whole layout."""
    return sum(group_size(size, sizes) for _, size, *_ in groups)


def expand(groups, sizes: dict[str, int]) -> list[tuple[str, str]]:
    """``(name, unit)`` of every column: ``name_1 .. name_n``, or ``name`` for size ``"1"``.

    ``groups`` are ``(name, size, unit)``.
    """
    out = []
    for name, size, unit in groups:
        n = group_size(size, sizes)
        if size == "1":
            out.append((name, unit))
        else:
            out.extend((f"{name}_{i + 1}", unit) for i in range(n))
    return out


def arrays_type(name: str, fields, module: str, doc: str):
    """A named tuple class of ``fields`` for the compiled kernels (numba types it by field)."""
    cls = collections.namedtuple(name, list(fields), module=module)
    cls.__doc__ = doc
    return cls


def bundle_type(name: str, declaration, module: str, doc: str):
    """A named tuple class with one field per entry ``(field, *description)`` of ``declaration``.

    The kernels' bundles of buffers (``PlantBuffers``, ``ControllerBuffers``,
    ``LoopChunk``) are declared as such tuples beside the code that owns them.
    """
    return arrays_type(name, tuple(entry[0] for entry in declaration), module, doc)
