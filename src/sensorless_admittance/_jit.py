"""Kernels: plain functions over arrays and typed records, compiled by numba or run as they are.

Every part of the control step is written once, as functions marked
:func:`kernel`, in the subset of Python that numba compiles: loops over
arrays, ``math``, and ``NamedTuple`` records of arrays. Run as Python they
are the readable reference; :func:`compile_entry` hands them to numba
(``register_jitable``) and compiles an entry point that calls them, with the
very same results. Importing this module imports no numba: it loads when the
first compiled step is built.

A record's arrays are views of one flat buffer, cut by the part's layout
function with :func:`take` (slices in Python, reference-count-free views in
numba: sliced views cost a reference count at every call). A family of parts
with one operation (the observers' update) registers each member's function
for its record type with :func:`dispatch`; the call picks it by the type, in
Python and in numba alike.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

import numpy as np

__all__ = [
    "Dispatch",
    "compile_entry",
    "dispatch",
    "kernel",
    "layout",
    "numba_available",
    "read",
    "take",
    "take2",
    "take3",
]

_F = TypeVar("_F", bound=Callable[..., Any])
_KERNELS: list[Callable[..., Any]] = []
_LAYOUTS: set[Callable[..., Any]] = set()
_DISPATCHES: list[Dispatch] = []
_REGISTERED: list[int] = [0, 0]  # kernels and dispatches handed to numba so far
_VIEWS: list[bool] = [False]  # the views' numba implementations are registered
# the kernels allocate nothing and their views count no references: without numba's
# runtime (reference counting at every call) the machine code is a fraction, and builds so
# (and inlined by LLVM into the entry point: a call passes every array of its records field
# by field, and views no part uses are then never made). Python never calls a compiled
# kernel, so none gets the wrappers that would (a fifth of the first build's time).
_WRAPPERS: Any = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}
_OPTIONS: Any = {"_nrt": False, "forceinline": True, **_WRAPPERS}
_LAYOUT_OPTIONS: Any = {"forceinline": True, **_WRAPPERS}


def kernel(fn: _F) -> _F:
    """Mark ``fn`` as a kernel: Python as it is, compiled inside a compiled entry point."""
    _KERNELS.append(fn)
    return fn


def layout(fn: _F) -> _F:
    """Mark ``fn`` as a layout kernel: one that returns views of a buffer (:func:`take`).

    (Compiled with numba's runtime, which returning a new array needs; the
    other kernels allocate nothing and are compiled without it.)
    """
    _LAYOUTS.add(fn)
    return kernel(fn)


def is_layout(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` is marked :func:`layout` (a compiled step can cut records with it)."""
    return fn in _LAYOUTS


class Dispatch:
    """One operation of a family of records: the function registered for the record's type.

    Args:
        name: What the operation is called (for errors).
    """

    def __init__(self, name: str):
        self.name = name
        self.table: dict[type, Callable[..., Any]] = {}

    def register(self, record: type) -> Callable[[_F], _F]:
        """Decorator: ``fn`` is the operation for records of type ``record`` (a kernel too)."""

        def add(fn: _F) -> _F:
            self.table[record] = kernel(fn)
            return fn

        return add

    def __call__(self, rec: Any, *args: Any) -> Any:
        return self.table[type(rec)](rec, *args)


def dispatch(name: str) -> Dispatch:
    """A new operation dispatched on its first argument's record type."""
    op = Dispatch(name)
    _DISPATCHES.append(op)
    return op


def take(buf: np.ndarray, o: int, size: int) -> tuple[np.ndarray, int]:
    """The ``size`` entries of ``buf`` from ``o`` on, and the offset after them."""
    return buf[o : o + size], o + size


def take2(buf: np.ndarray, o: int, rows: int, cols: int) -> tuple[np.ndarray, int]:
    """:func:`take` as a ``rows`` x ``cols`` matrix (row-major)."""
    return buf[o : o + rows * cols].reshape(rows, cols), o + rows * cols


def take3(buf: np.ndarray, o: int, a: int, b: int, c: int) -> tuple[np.ndarray, int]:
    """:func:`take` as an ``a`` x ``b`` x ``c`` array."""
    return buf[o : o + a * b * c].reshape(a, b, c), o + a * b * c


def read(address: int, rows: int, cols: int) -> np.ndarray:
    """A ``rows`` x ``cols`` view of the float64 memory at ``address`` (compiled only)."""
    raise RuntimeError("read() runs compiled only: Python passes the arrays themselves")


def numba_available() -> bool:
    """Whether numba can be imported (the compiled step needs it)."""
    return importlib.util.find_spec("numba") is not None


def register() -> Any:
    """Hand every kernel, dispatch and view to numba (once); return the ``numba`` module."""
    import numba

    if not _VIEWS[0]:
        _register_views(numba)
        _VIEWS[0] = True
    from numba.extending import overload, register_jitable

    for fn in _KERNELS[_REGISTERED[0] :]:  # those of modules imported since, too
        register_jitable(**(_LAYOUT_OPTIONS if fn in _LAYOUTS else _OPTIONS))(fn)
    for op in _DISPATCHES[_REGISTERED[1] :]:
        _overload_dispatch(op, overload)
    _REGISTERED[:] = len(_KERNELS), len(_DISPATCHES)
    return numba


def _register_views(numba: Any) -> None:
    """The views (:func:`take` and friends, :func:`read`) as numba implements them."""
    from numba.core import cgutils, types
    from numba.extending import intrinsic, overload

    def pointer_typing(typingctx: Any, address: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], cgutils.voidptr_t)

        return types.voidptr(address), codegen

    pointer: Any = intrinsic(pointer_typing)
    carray = numba.carray

    def dtype_of(buf: Any) -> Any:
        return np.int64 if isinstance(buf.dtype, types.Integer) else np.float64

    @overload(take, jit_options=_LAYOUT_OPTIONS)
    def _take(buf: Any, o: Any, size: Any) -> Any:
        dt = dtype_of(buf)

        def impl(buf: Any, o: Any, size: Any) -> Any:
            return carray(pointer(buf.ctypes.data + 8 * o), (size,), dt), o + size

        return impl

    @overload(take2, jit_options=_LAYOUT_OPTIONS)
    def _take2(buf: Any, o: Any, rows: Any, cols: Any) -> Any:
        dt = dtype_of(buf)

        def impl(buf: Any, o: Any, rows: Any, cols: Any) -> Any:
            view = carray(pointer(buf.ctypes.data + 8 * o), (rows, cols), dt)
            return view, o + rows * cols

        return impl

    @overload(take3, jit_options=_LAYOUT_OPTIONS)
    def _take3(buf: Any, o: Any, a: Any, b: Any, c: Any) -> Any:
        dt = dtype_of(buf)

        def impl(buf: Any, o: Any, a: Any, b: Any, c: Any) -> Any:
            view = carray(pointer(buf.ctypes.data + 8 * o), (a, b, c), dt)
            return view, o + a * b * c

        return impl

    @overload(read, jit_options=_LAYOUT_OPTIONS)
    def _read(address: Any, rows: Any, cols: Any) -> Any:
        def impl(address: Any, rows: Any, cols: Any) -> Any:
            return carray(pointer(address), (rows, cols), np.float64)

        return impl


def _overload_dispatch(op: Dispatch, overload: Any) -> None:
    table = op.table

    @overload(op, jit_options=_OPTIONS)
    def _typed(rec: Any, *args: Any) -> Any:
        impl = table.get(getattr(rec, "instance_class", type(None)))
        if impl is None:
            return None

        def run(rec: Any, *args: Any) -> Any:
            return impl(rec, *args)

        return run


def address(buf: np.ndarray) -> int:
    """The address of an array's first entry (what a compiled entry point reads it at)."""
    return int(buf.ctypes.data)


# ------------------------------------------------------------------ entry points
def _sources() -> str:
    """A digest of every module that holds a kernel (the compiled code depends on all)."""
    digest = hashlib.sha256()
    for name in sorted({fn.__module__ for fn in _KERNELS} | {__name__}):
        file = getattr(sys.modules.get(name), "__file__", None)
        digest.update(name.encode())
        if file is not None and Path(file).is_file():  # (kernels of a script have none)
            digest.update(Path(file).read_bytes())
    return digest.hexdigest()[:20]


def _cache_folder() -> Path | None:
    """A writable folder for the generated entry modules (numba caches beside them)."""
    candidates = []
    if os.environ.get("NUMBA_CACHE_DIR"):
        candidates.append(Path(os.environ["NUMBA_CACHE_DIR"]) / "sensorless_admittance")
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates.append(Path(base) / "sensorless_admittance")
    candidates.append(Path(tempfile.gettempdir()) / f"sensorless_admittance-{os.getuid()}")
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / ".writable"
            probe.write_text("")
            return folder
        except OSError:
            continue
    return None


_ENTRIES: dict[str, ModuleType] = {}


def compile_entry(source: str, name: str) -> ModuleType:
    """Compile the entry points of ``source`` (a module's text); return the module.

    ``source`` defines functions decorated ``@njit(signature)`` that call
    kernels. It is written to a file named after a digest of itself and of
    every kernel module, so numba's on-disk cache (keyed by that file) is
    never stale: a changed kernel is a new file. Where no folder is writable
    it is compiled in memory, uncached; nothing fails.
    """
    numba = register()
    key = hashlib.sha256((source + _sources()).encode()).hexdigest()[:20]
    if key in _ENTRIES:
        return _ENTRIES[key]
    folder = _cache_folder()
    module_name = f"_sensorless_admittance_{name}_{key}"
    cached = folder is not None
    if folder is not None:
        path = folder / f"{module_name}.py"
        try:
            if not path.exists():
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(source)
                tmp.replace(path)  # atomic: another process may be writing the same
        except OSError:
            cached = False
    module = ModuleType(module_name)
    module.__dict__["njit"] = _njit(numba, cached)
    if cached and folder is not None:
        module.__file__ = str(folder / f"{module_name}.py")
        code = compile(source, module.__file__, "exec")
    else:
        code = compile(source, f"<{module_name}>", "exec")
    sys.modules[module_name] = module
    exec(code, module.__dict__)
    _ENTRIES[key] = module
    return module


def _njit(numba: Any, cache: bool) -> Callable[..., Any]:
    def njit(*signature: str, **options: Any) -> Callable[[_F], _F]:
        def build(fn: _F) -> _F:
            if cache:
                try:
                    return numba.njit(*signature, cache=True, **options)(fn)
                except RuntimeError:  # numba found no cache locator after all
                    pass
            return numba.njit(*signature, **options)(fn)

        return build

    return njit


def entry_point(dispatcher: Any) -> Callable[..., Any]:
    """The compiled function of a one-signature dispatcher, called without type dispatch.

    (About 100 ns less a call.) Only for arguments of that signature, which
    the caller guarantees; the dispatcher itself where numba does not expose it.
    """
    try:
        return dispatcher.overloads[dispatcher.signatures[0]].entry_point
    except (AttributeError, IndexError, KeyError):  # pragma: no cover - another numba
        return dispatcher
