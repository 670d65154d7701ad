"""libm's exp and log for the kernels, called without glibc's errno wrapper.

A compiled ``math.exp`` calls numba's ``numba_exp``, which calls glibc's
``exp@@GLIBC_2.29``: a wrapper that calls ``__ieee754_exp`` (the ifunc-selected
kernel, ``__ieee754_exp_fma`` on this machine) and sets errno on overflow, about 19
of the 54 instructions of a call (issue 22). glibc still exports the kernel itself
as the compat symbol ``__exp_finite@GLIBC_2.15``, which ``dlsym`` does not see but
``dlvsym`` does: the same function, so the same result to the bit, without the
wrapper. :func:`libm_exp` and :func:`libm_log` compile to a direct call of it;
where this libm has no such symbol (not glibc, or a glibc without the compat
symbols) they are ``math.exp`` and ``math.log``, compiled as numba does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math

import llvmlite.binding as llvm
import llvmlite.ir as llvm_ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

__all__ = ["libm_exp", "libm_log", "uses_glibc_kernel"]


def _libm_kernel(name: str) -> int:
    """Address of glibc's ``__<name>_finite`` (0 where this libm has none)."""
    try:
        libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
        dlvsym = ctypes.CDLL(None).dlvsym
    except (OSError, AttributeError):
        return 0
    dlvsym.restype = ctypes.c_void_p
    dlvsym.argtypes = (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)
    return dlvsym(libm._handle, f"__{name}_finite".encode(), b"GLIBC_2.15") or 0


def _libm_intrinsic(name: str):
    """A compiled float64 call of the symbol ``tendonarm_<name>`` (pure, no wrapper)."""

    def call(typingctx, x):
        def codegen(context, builder, signature, args):
            fnty = llvm_ir.FunctionType(llvm_ir.DoubleType(), [llvm_ir.DoubleType()])
            fn = cgutils.insert_pure_function(builder.module, fnty, name=f"tendonarm_{name}")
            return builder.call(fn, args)

        return types.float64(types.float64), codegen

    call.__name__ = f"_libm_{name}_call"
    return intrinsic(call)


#: name -> whether libm_<name> compiles to glibc's kernel in this process
_DIRECT: dict[str, bool] = {}


def uses_glibc_kernel(name: str) -> bool:
    """Whether compiled ``libm_<name>`` ("exp", "log") calls glibc's kernel directly.

    Parameters
    ----------
    name : str

    Returns
    -------
    bool
        False where this libm has no ``__<name>_finite@GLIBC_2.15`` (then ``math.<name>``).
    """
    return _DIRECT.get(name, False)


def _libm_overload(py_func, name: str):
    """Compile ``py_func`` (math's ``name``) as a direct call of glibc's kernel where found."""
    address = _libm_kernel(name)
    _DIRECT[name] = bool(address)
    if address:
        llvm.add_symbol(f"tendonarm_{name}", address)
        kernel = _libm_intrinsic(name)

    @overload(py_func)
    def _compiled(x):
        if address and x == types.float64:
            return lambda x: kernel(x)
        return py_func

    return py_func


def libm_exp(x):
    """``math.exp(x)``; compiled, glibc's own ``__ieee754_exp`` (the same bits, no wrapper)."""
    return math.exp(x)


def libm_log(x):
    """``math.log(x)``; compiled, glibc's own ``__ieee754_log`` (the same bits, no wrapper)."""
    return math.log(x)


_libm_overload(libm_exp, "exp")
_libm_overload(libm_log, "log")
