"""A kernel's fixed arguments packed once, so that a call from Python passes an address.

A compiled kernel called from Python unboxes every argument on every call: a
``ControllerArrays`` of 125 fields (26 arrays, 99 scalars) costs more to
unbox (about 1.4 us) than a whole control period takes inside the compiled
loop. The steppable objects (:class:`~tendonarm.control.controller.Controller`,
:class:`~tendonarm.sim.steppable.Plant`) call their kernels once per period
with the same arrays, so they unbox them once: :func:`pack` stores the native
value of a tuple of those arguments (numba's own in-memory representation:
for an array its data pointer, shape and strides) in a byte buffer, and a
kernel given the buffer's address and the tuple's type (a ``TypeRef``, which
unboxes to nothing) loads it back with :func:`load`.

The stored arrays are borrowed: they are unboxed by a kernel compiled without
numba's runtime (``jit_hot``), so no reference is taken, and the packed value
stays valid exactly as long as every array in it is alive and is never
reallocated. The owner keeps them as attributes and writes into them in place.
Compiled code only: under ``NUMBA_DISABLE_JIT=1`` the objects call the kernels
with the arrays themselves.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from tendonarm._jit import jit_hot

__all__ = ["ANY_VECTOR", "Packed", "load", "pack", "packed_entry"]


def _pointer(context, builder, addr, ty):
    return builder.inttoptr(addr, context.get_value_type(ty).as_pointer())


@intrinsic
def _store(typingctx, addr, value):
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        builder.store(args[1], _pointer(context, builder, args[0], signature.args[1]))
        return context.get_dummy_value()

    return types.none(addr, value), codegen


@intrinsic
def load(typingctx, addr, tref):
    """The value of type ``tref.instance_type`` stored at ``addr`` by :func:`pack` (in kernels)."""
    if not (isinstance(addr, types.Integer) and isinstance(tref, types.TypeRef)):
        return None
    ty = tref.instance_type

    def codegen(context, builder, signature, args):
        return builder.load(_pointer(context, builder, args[0], ty))

    return ty(addr, tref), codegen


@intrinsic
def _sizeof(typingctx, tref):
    if not isinstance(tref, types.TypeRef):
        return None
    ty = tref.instance_type

    def codegen(context, builder, signature, args):
        return context.get_constant(types.intp, context.get_abi_sizeof(context.get_value_type(ty)))

    return types.intp(tref), codegen


@jit_hot
def packed_size(tref):
    """Bytes of the native value of type ``tref``."""
    return _sizeof(tref)


@jit_hot
def pack(addr, value):
    """Store the native value of ``value`` at ``addr`` (its arrays borrowed, see the module)."""
    _store(addr, value)
    return 0


class Packed:
    """The native value of the tuple ``values``, stored once; pass :attr:`addr` and :attr:`tref`.

    Parameters
    ----------
    values : tuple
        The kernel's fixed arguments (named tuples of arrays and scalars, arrays);
        the caller keeps every array in it alive and unmoved.
    """

    def __init__(self, values: tuple):
        self.values = values  # keeps the arrays alive
        self.tref = numba.typeof(values)
        n = packed_size(self.tref)
        self._buffer = np.zeros(max(1, (n + 7) // 8), dtype=np.float64)  # 8-byte aligned
        self.addr = int(self._buffer.ctypes.data)
        pack(self.addr, values)


#: The type of the borrowed measurement arrays a packed kernel copies in: float64, any strides.
ANY_VECTOR = types.Array(types.float64, 1, "A")


def packed_entry(kernel, packed: Packed, *arg_types):
    """``kernel``'s compiled entry point for ``(addr, tref, *arg_types)`` (numba types).

    Calling the entry point skips the dispatcher's type resolution; the caller
    must pass arguments of exactly these types (an array of ``ANY_VECTOR``: an
    ndarray of float64 and one dimension, checked by the caller).
    """
    sig = (types.int64, numba.typeof(packed.tref), *arg_types)
    kernel.compile(sig)  # or load it from the cache; nothing runs
    return kernel.overloads[sig].entry_point
