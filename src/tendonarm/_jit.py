"""One place that decides how hot loops are compiled.

Every kernel in tendonarm is plain numeric Python decorated with :func:`jit`.
With numba present and ``NUMBA_DISABLE_JIT`` unset, the kernel is compiled
(``nopython``, cached on disk); with ``NUMBA_DISABLE_JIT=1`` numba returns the
function itself, so the very same source runs as ordinary Python. Tests
compare the two.

The on-disk cache lives in ``$NUMBA_CACHE_DIR`` when set (read-only
installs), else in ``~/.cache/tendonarm/numba``, in a sub-folder named after a
hash of the package's kernel sources (every module with an ``@jit`` and every
module of the package they import from, transitively).
numba invalidates a cached kernel only when
its own file changes, not when a kernel it calls from another module does;
the hash makes any source change start a fresh cache instead of running a
stale inlined callee.

Compiling takes long on a first run (about a minute for the closed loop), so a
kernel compiled rather than loaded from the cache says so on stderr, one line
when it starts and one with its time (:class:`_CompileNotice`): when stderr is
a terminal, or always with ``TENDONARM_COMPILE_NOTICE=1`` (never with ``0``).

Importing tendonarm changes nothing in numba's configuration: the cache folder
is given to each tendonarm kernel by its own cache object (:class:`_KernelCache`,
whose locator is :class:`_KernelCacheLocator`), so other numba code in the same
process keeps its own caching (``numba.config.CACHE_DIR``, ``__pycache__``).
Nor does it change how numba compiles other code: while, and only while, a
tendonarm kernel compiles, numba's inliner deep-copies a callee's IR with one memo
per inlining instead of one per block (:class:`_SharedMemoCopy`), which makes the
same IR faster (the first compile of the closed loop -17 % CPU); it is skipped on a
numba whose inliner looks different.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numba
from numba._dispatcher import compute_fingerprint
from numba.core import cgutils, event, types

# numba's own caching classes (the ones its cache=True uses; underscored, but unchanged
# for many releases): tests/test_jit.py checks the cache end to end on the installed numba
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)
from numba.core.dispatcher import Dispatcher
from numba.core.errors import TypingError

F = TypeVar("F", bound=Callable[..., Any])

_PACKAGE = Path(__file__).resolve().parent


_IMPORT = re.compile(
    rb"^\s*(?:from\s+tendonarm((?:\.\w+)*)\s+import\s+([\w\s,()]+)|import\s+tendonarm((?:\.\w+)+))",
    re.MULTILINE,
)


def _module_file(dotted: str) -> Path | None:
    """The file of the module ``tendonarm<dotted>``, if it is one (not a package)."""
    if not dotted:
        return None
    candidate = _PACKAGE.joinpath(*dotted.strip(".").split(".")).with_suffix(".py")
    # packages' __init__ files only re-export: a kernel reads the defining module's globals
    return candidate if candidate.is_file() else None


def _imported_files(text: bytes) -> set[Path]:
    """The package's modules that ``text`` imports from (``from tendonarm.x import y`` ...)."""
    out: set[Path] = set()
    for m in _IMPORT.finditer(text):
        dotted = (m.group(1) or m.group(3) or b"").decode()
        names = m.group(2).decode() if m.group(2) else ""
        for name in re.findall(r"\w+", names):  # ``from tendonarm.a import b``: b may be a module
            f = _module_file(f"{dotted}.{name}")
            if f is not None:
                out.add(f)
        f = _module_file(dotted)
        if f is not None:
            out.add(f)
    return out


def _kernel_sources() -> list[Path]:
    """The files whose change can change compiled code, sorted.

    The modules that hold kernels, this one, and every module of the package they
    import from, transitively: a kernel freezes the globals it reads (the controller's
    layout constants, say) at compile time, and numba's own cache check sees only the
    kernel's file.
    """
    todo = [p for p in _PACKAGE.rglob("*.py") if p.name == "_jit.py" or b"@jit" in p.read_bytes()]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo.extend(_imported_files(path.read_bytes()) - seen)
    return sorted(seen)


@functools.cache
def source_hash() -> str:
    """A hash of the kernel sources: what the cache folder and a sweep's run keys are named by.

    Returns
    -------
    str
        16 hex digits of the SHA-1 of every file of :func:`_kernel_sources`
        (path and content); any change of a kernel, or of a module a kernel
        reads from, changes it.
    """
    h = hashlib.sha1()
    for path in _kernel_sources():
        h.update(path.relative_to(_PACKAGE).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Folder of the compiled-kernel cache of this exact version of the sources.

    Returns
    -------
    pathlib.Path
        ``$NUMBA_CACHE_DIR/<hash>`` when that variable is set, else
        ``$XDG_CACHE_HOME/tendonarm/numba/<hash>`` (``~/.cache`` without
        ``XDG_CACHE_HOME``); ``<hash>`` is 16 hex digits of the kernel sources'
        SHA-1.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "tendonarm", "numba"
    )
    return Path(base) / source_hash()


class _KernelCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba's per-function cache locator, pointed at :func:`cache_dir`.

    The layout inside is numba's own (a sub-folder per source folder, files
    keyed by the function's name and line, stamped with its file's content
    hash), as ``numba.config.CACHE_DIR`` would give, but for tendonarm's
    kernels only.
    """

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_dir() / self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self):
        return self._cache_path


class _KernelCacheImpl(CompileResultCacheImpl):
    # only ours: numba's fall-backs (__pycache__ beside the source, the user-wide
    # folder) would not see the source hash, and could serve a stale inlined callee
    _locator_classes: ClassVar[list[type]] = [_KernelCacheLocator]


class _KernelCache(FunctionCache):
    """numba's on-disk function cache, located by :class:`_KernelCacheLocator`."""

    _impl_class = _KernelCacheImpl


def _with_cache(dispatcher: F) -> F:
    """Give a compiled kernel its on-disk cache (what ``cache=True`` does, in our folder)."""
    if not isinstance(dispatcher, Dispatcher):
        return dispatcher  # NUMBA_DISABLE_JIT=1: numba returned the plain function
    try:
        dispatcher._cache = _KernelCache(dispatcher.py_func)
    except RuntimeError:  # no locator: the folder cannot be created or written
        _warn_uncached()
    return dispatcher


@functools.cache
def _warn_uncached() -> None:
    warnings.warn(
        f"tendonarm cannot write its kernel cache in {cache_dir()}: kernels are compiled "
        "afresh in every process (about 45 s); set NUMBA_CACHE_DIR to a writable folder",
        RuntimeWarning,
        stacklevel=4,
    )


class _CompileNotice(event.Listener):
    """numba's ``numba:compile`` events of tendonarm's kernels, as lines on stderr.

    Only the outermost compile of a thread is announced (the kernels it calls
    compile inside it); a kernel loaded from the cache raises no event.
    """

    def __init__(self):
        self._local = threading.local()

    @staticmethod
    def _wanted() -> bool:
        flag = os.environ.get("TENDONARM_COMPILE_NOTICE", "")
        if flag in ("0", "1"):
            return flag == "1"
        return sys.stderr is not None and sys.stderr.isatty()

    def on_start(self, event):
        stack = self._local.__dict__.setdefault("stack", [])
        func = getattr(event.data["dispatcher"], "py_func", None)
        module = getattr(func, "__module__", "") or ""
        say = not stack and module.startswith("tendonarm.") and self._wanted()
        if say:
            where = module.removeprefix("tendonarm.")
            print(
                f"tendonarm: compiling {func.__name__} ({where}); once, then cached in "
                f"{cache_dir()}",
                file=sys.stderr,
                flush=True,
            )
        ours = module.startswith("tendonarm.")
        _COMPILING.depth = getattr(_COMPILING, "depth", 0) + ours
        stack.append((func, time.perf_counter(), say, ours))

    def on_end(self, event):
        func, started, said, ours = self._local.stack.pop()
        _COMPILING.depth -= ours
        if said:
            took = time.perf_counter() - started
            line = f"tendonarm: compiled {func.__name__} in {took:.1f} s"
            print(line, file=sys.stderr, flush=True)


#: ``depth``: how many of tendonarm's kernels this thread is compiling (nested)
_COMPILING = threading.local()

event.register("numba:compile", _CompileNotice())


class _SharedMemoCopy:
    """The ``copy`` module as numba's inliner sees it: one deep-copy memo per inlining.

    ``InlineWorker.inline_ir`` copies the callee's IR block by block, each with a
    fresh memo, and every variable drags the function's whole ``Scope`` (all its
    variables) into the copy: blocks times variables objects, twice per call site
    (``copy.deepcopy`` was 30 % of compiling the initial allocation, 90 % of its
    inlining). With one memo for the blocks of one ``inline_ir`` call the scope is
    copied once, shared by the copied blocks as by the original ones; the IR after
    inlining (variable names, statements) is the same, so is the machine code.
    Outside a compile of tendonarm's kernels (:data:`_COMPILING`) numba's own
    behaviour is kept: no memo is shared.
    """

    def __init__(self, module):
        self._module = module
        self._local = threading.local()

    def __getattr__(self, name):
        return getattr(self._module, name)

    def deepcopy(self, x, memo=None):
        stack = getattr(self._local, "memos", None)
        if memo is None and stack:
            memo = stack[-1]
        return self._module.deepcopy(x, memo)

    def around(self, method):
        @functools.wraps(method)
        def inline_ir(worker, *args, **kwargs):
            if not getattr(_COMPILING, "depth", 0):
                return method(worker, *args, **kwargs)
            stack = self._local.__dict__.setdefault("memos", [])
            stack.append({})
            try:
                return method(worker, *args, **kwargs)
            finally:
                stack.pop()

        return inline_ir


def _share_inline_memo() -> None:
    """Install :class:`_SharedMemoCopy` in numba's inliner, where its code is as expected."""
    import copy

    from numba.core import inline_closurecall as icc

    method = getattr(getattr(icc, "InlineWorker", None), "inline_ir", None)
    code = getattr(method, "__code__", None)
    if getattr(icc, "copy", None) is not copy or code is None or "copy_ir" not in code.co_varnames:
        return  # another numba: leave its inliner alone
    icc.copy = shim = _SharedMemoCopy(copy)
    icc.InlineWorker.inline_ir = shim.around(method)


_share_inline_memo()


def jit(func: F) -> F:
    """Compile ``func`` in nopython mode with an on-disk cache."""
    return _with_cache(numba.njit(nogil=True, error_model="numpy")(func))


def jit_inline(func: F) -> F:
    """:func:`jit`, inlined into its compiled callers.

    For the few kernels called every control period: a call that numba does
    not inline increments and decrements the reference count of every array
    it passes (a ``PlantArrays`` carries 15), which costs more than their
    arithmetic.
    """
    return _with_cache(numba.njit(nogil=True, error_model="numpy", inline="always")(func))


def jit_hot(func: F) -> F:
    """:func:`jit` without reference counting, for the kernels inside the control loop.

    numba's ``_nrt=False`` drops the increments and decrements of array
    reference counts around every call (2 atomic operations per array
    passed); such a kernel must not allocate, and calls only kernels of its
    kind. Halves the cost of a control period.
    """
    return _with_cache(numba.njit(nogil=True, error_model="numpy", _nrt=False)(func))


def jit_hot_inline(func: F) -> F:
    """:func:`jit_hot`, inlined into its compiled callers (see :func:`jit_inline`)."""
    return _with_cache(
        numba.njit(nogil=True, error_model="numpy", inline="always", _nrt=False)(func)
    )


def jit_entry(func: F) -> F:
    """:func:`jit_hot` that keeps the GIL: an entry point called from Python once per period.

    Releasing and re-taking the GIL around a call (``nogil=True``) costs a
    single-threaded caller about 400 instructions; the steppable objects'
    packed kernels (a few microseconds each, called from the caller's own
    Python loop) hold it instead. Call it only from Python, never from a
    thread that must run beside other Python threads for long.
    """
    return _with_cache(numba.njit(nogil=False, error_model="numpy", _nrt=False)(func))


def native_address(dispatcher, args: tuple) -> int:
    """The address of ``dispatcher``'s machine code for the types of ``args``, for :func:`call_at`.

    Compiles the kernel for ``numba.typeof`` of each argument, or loads it from the
    cache, once per process and types (looked up by numba's type fingerprint of
    each argument: 0.01 ms for the controller's bundles, ``typeof`` 1.4 ms).

    Parameters
    ----------
    dispatcher : numba Dispatcher
        A compiled kernel (under ``NUMBA_DISABLE_JIT=1`` the plain function).
    args : tuple
        Arguments of the types the compiled caller passes (``0.0`` for a float64,
        ``np.zeros(1)`` for a C-contiguous float64 vector, the bundles themselves).

    Returns
    -------
    int
        The entry's address in this process; -1 when kernels are not compiled
        (:func:`call_at` then calls the function itself).
    """
    if not isinstance(dispatcher, Dispatcher):
        return -1
    try:  # numba's own type key of a value (its dispatcher caches types by it): ~1 % of typeof
        key = (dispatcher, tuple(compute_fingerprint(a) for a in args))
    except (TypeError, ValueError, NotImplementedError):
        key = None
    if key in _ADDRESSES:
        return _ADDRESSES[key]
    sig = tuple(numba.typeof(a) for a in args)
    dispatcher.compile(sig)
    cres = dispatcher.overloads[sig]
    address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    if key is not None:
        _ADDRESSES[key] = address
    return address


#: native_address's results in this process, by kernel and the arguments' type fingerprints
_ADDRESSES: dict = {}


def _call_at_typer(typingctx, fn, address, *args):
    """:func:`call_at`'s typing: the callee compiled (or loaded) for ``args``, not linked."""
    if not isinstance(fn, types.Dispatcher) or not isinstance(address, types.Integer):
        raise TypingError("call_at(kernel, address, *args): a compiled kernel and an int address")
    for a in args:
        if isinstance(a, types.Array) and (a.layout != "C" or not a.mutable or not a.aligned):
            # the callee's address is looked up for np.zeros-like vectors (native_address)
            raise TypingError(f"call_at passes C-contiguous writable aligned arrays only, got {a}")
    callee = fn.get_call_type(typingctx, args, {})

    def codegen(context, builder, sig, llargs):
        restype, argtypes = callee.return_type, callee.args
        fnty = context.call_conv.get_function_type(restype, argtypes)
        ptr = builder.inttoptr(llargs[1], fnty.as_pointer())
        # the trailing arguments arrive as one tuple (the typer's ``*args``)
        packed = cgutils.unpack_tuple(builder, llargs[2], len(args))
        values = [
            context.cast(builder, v, t, ct)
            for v, t, ct in zip(packed, args, argtypes, strict=True)
        ]
        status, res = context.call_conv.call_function(builder, ptr, restype, argtypes, values)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return res

    return callee.return_type(fn, address, types.StarArgTuple(args)), codegen


def _call_at_python(fn, address, *args):
    """call_at(kernel, address, *args): ``kernel(*args)``, through ``address`` when compiled.

    In a compiled kernel the call goes through the machine-code address
    ``address`` (:func:`native_address` of the same kernel for arguments of the
    same types) instead of a direct call: numba links a directly called kernel's
    LLVM module into its caller's and optimises and emits it once more, which for
    the controller step inside ``run_loop`` cost the first compile of the closed
    loop several seconds. The callee is compiled (or loaded) separately, once. As
    Python (``NUMBA_DISABLE_JIT=1``) it calls ``kernel`` itself.
    """
    return fn(*args)


if numba.config.DISABLE_JIT:
    call_at = _call_at_python
else:
    from numba.extending import intrinsic

    call_at = intrinsic(_call_at_typer)
    call_at.__doc__ = _call_at_python.__doc__


def is_compiled() -> bool:
    """Whether kernels are compiled in this process (False under NUMBA_DISABLE_JIT=1)."""
    return not numba.config.DISABLE_JIT
