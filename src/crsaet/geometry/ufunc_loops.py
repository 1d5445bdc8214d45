"""numpy's own float64 loops, called from compiled code (imported on first use: imports numba).

numpy computes float64 ``tanh``, ``log``, ``log1p``, ``cos``, ``sin``, ``arccos`` and
``arctan2`` with code it picks for the processor when it is imported (its own SIMD code on
x86-64 processors with AVX2 or AVX-512), whose last bits differ from the C library's, which
numba's ``np.tanh`` and ``math.tanh`` call (docs/results.md, "Reproducibility across
machines"). So the engine's kernels used to stop before each such function and leave it to
numpy, between two compiled calls. A kernel that calls the loop numpy itself runs gets
numpy's values bit for bit, on any processor, in one compiled call:

- :func:`loop_table` reads, for each function of :data:`FUNCTIONS`, the inner loop the ufunc
  holds for its all-float64 signature (``PyUFuncObject.functions`` and ``.data``, members of
  numpy's documented C API), and checks every loop against the ufunc itself
  (:func:`check`): random values, special values (signed zeros, infinities, NaN,
  subnormals, the domain's edges), the short lengths of every SIMD width's tail, unaligned
  starts, strided inputs and repeated second operands. It returns the
  ``(len(FUNCTIONS), 2)`` table of (loop, data) addresses, or None when a loop cannot be
  found or gives other values (a numpy whose layout differs): the callers then take their
  numpy form. :func:`loops` gives a kernel the rows it needs, in the order its module
  declares.
- :func:`call1` and :func:`call2`, compiled, call a loop of the table on 1-D float64 arrays
  with numpy's loop convention ``loop(args, dimensions, steps, data)``, as the ufunc calls
  it on the same arrays.

The table holds addresses of this process (it is built at run time, never cached on disk);
kernels take it as an argument, so their cached machine code stays valid.
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

FUNCTIONS = (
    "log", "log1p", "tanh", "exp", "cos", "sin", "arccos", "arctan2", "hypot", "remainder",
)  # fmt: skip
"""The ufuncs whose loops :func:`loop_table` finds and checks."""

_PTR = ctypes.sizeof(ctypes.c_void_p)


class _UFuncHead(ctypes.Structure):
    """The leading members of numpy's ``PyUFuncObject`` (numpy/ufuncobject.h)."""

    _fields_ = [
        ("ob_head", ctypes.c_byte * object.__basicsize__),  # PyObject_HEAD
        ("nin", ctypes.c_int),
        ("nout", ctypes.c_int),
        ("nargs", ctypes.c_int),
        ("identity", ctypes.c_int),
        ("functions", ctypes.c_void_p),
        ("data", ctypes.c_void_p),
        ("ntypes", ctypes.c_int),
        ("reserved1", ctypes.c_int),
        ("name", ctypes.c_char_p),
        ("types", ctypes.c_void_p),
    ]


def float64_loop(ufunc: np.ufunc) -> tuple[int, int] | None:
    """The (loop, data) addresses of ``ufunc``'s first all-float64 loop, the one numpy
    selects for float64 arguments; None when the object does not read as a ufunc."""
    if type(ufunc) is not np.ufunc:
        return None
    head = _UFuncHead.from_address(id(ufunc))
    if not 0 < head.ntypes < 1024:
        return None
    if (head.nin, head.nout, head.nargs) != (ufunc.nin, ufunc.nout, ufunc.nargs):
        return None
    if head.name != ufunc.__name__.encode() or not head.functions or not head.types:
        return None
    nargs, code = head.nargs, np.dtype(np.float64).num
    codes = ctypes.string_at(head.types, head.ntypes * nargs)
    for i in range(head.ntypes):
        if all(c == code for c in codes[i * nargs : (i + 1) * nargs]):
            loop = ctypes.c_void_p.from_address(head.functions + i * _PTR).value
            data = ctypes.c_void_p.from_address(head.data + i * _PTR).value if head.data else 0
            return (loop, data or 0) if loop else None
    return None


LENGTHS = (*range(1, 18), 23, 31, 32, 33, 47, 63, 64, 65)
"""The short lengths :func:`check` compares at: every SIMD width's tails (2-8 values)."""


@functools.cache
def _sample(nin: int) -> list[NDArray[np.float64]]:
    """The inputs :func:`check` compares on (``nin`` arrays of equal length)."""
    rng = np.random.default_rng(20261225)
    tiny = np.finfo(np.float64).tiny
    special = np.array(
        [
            *(0.0, -0.0, np.inf, -np.inf, np.nan, tiny, -tiny, tiny / 8, 1.0, -1.0, 1e-6),
            *(1 - 1e-6, 0.5, -0.5, np.pi, -np.pi, 2 * np.pi, 1e300, -1e300, 710.0, -745.0),
            *(20.0, -20.0),
        ]
    )
    wide = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, 4000),
            rng.uniform(-10.0, 10.0, 4000),
            rng.uniform(-1e4, 1e4, 1000),
            rng.uniform(0.0, 1e-5, 1000),
            np.exp(rng.uniform(-700.0, 700.0, 1000)),
            special,
        ]
    )
    return [wide, *(rng.permutation(wide) for _ in range(nin - 1))]


def check(table: NDArray[np.int64]) -> bool:
    """Whether every loop of ``table`` gives its ufunc's values, bit for bit (NaN as NaN),
    on the sample: whole, at the short :data:`LENGTHS`, from an unaligned start, strided (a column
    of a pose array, as numpy passes it) and, for two operands, against a repeated second
    operand (as numpy passes a scalar); each also in place on a contiguous copy, so that a
    kernel may pass another layout than numpy's only where the values do not depend on it."""
    with np.errstate(all="ignore"):
        for row, name in enumerate(FUNCTIONS):
            ufunc = getattr(np, name)
            xs = _sample(ufunc.nin)
            pieces = [slice(None), *(slice(0, n) for n in LENGTHS), slice(3, 3003)]
            cases = [[x[piece] for x in xs] for piece in pieces]
            cases.append([x[: x.size // 3 * 3].reshape(-1, 3)[:, 2] for x in xs])  # strided
            if ufunc.nin == 2:
                cases += [[xs[0], np.full(xs[0].size, c)] for c in (2.0 * np.pi, -0.75)]
            for args in cases:
                want = ufunc(*args) if ufunc.nin == 1 else ufunc(args[0], _scalar(args[1]))
                got = np.empty_like(want)
                if ufunc.nin == 1:
                    call1(table[row, 0], table[row, 1], args[0], got)
                else:
                    call2(table[row, 0], table[row, 1], args[0], args[1], got)
                # and the same values in place on a contiguous copy (the kernels' layouts)
                again = np.array(args[0])
                if ufunc.nin == 1:
                    call1(table[row, 0], table[row, 1], again, again)
                else:
                    call2(table[row, 0], table[row, 1], again, np.array(args[1]), again)
                for out in (got, again):
                    same = (out == want) | (np.isnan(out) & np.isnan(want))
                    if not (same.all() and np.array_equal(np.signbit(out), np.signbit(want))):
                        return False
    return True


def _scalar(y: NDArray[np.float64]) -> NDArray[np.float64] | float:
    """A repeated operand as the scalar numpy would be given, otherwise the array."""
    return float(y[0]) if y.size > 1 and (y == y[0]).all() else y


@functools.cache
def loop_table() -> NDArray[np.int64] | None:
    """The checked ``(len(FUNCTIONS), 2)`` table of numpy's loops, or None (see the module)."""
    found = [float64_loop(getattr(np, name)) for name in FUNCTIONS]
    if any(f is None for f in found):
        return None
    table = np.array(found, dtype=np.int64)
    table.flags.writeable = False
    return table if check(table) else None


@functools.cache
def loops(names: tuple[str, ...]) -> NDArray[np.int64] | None:
    """The ``(len(names), 2)`` rows of :func:`loop_table` for the ufuncs ``names``, in that
    order, or None. A kernel takes the rows in the order its own module declares, so that
    its cached machine code never indexes a table laid out in another file."""
    table = loop_table()
    if table is None:
        return None
    rows = np.ascontiguousarray(table[[FUNCTIONS.index(n) for n in names]])
    rows.flags.writeable = False
    return rows


def _loop_call(
    builder: Any, loop: Any, data: Any, n: Any, pointers: list[Any], steps: list[Any]
) -> None:
    """Emit ``loop(args, &n, steps, data)`` with the arrays' data pointers and strides."""
    char_p = ir.IntType(8).as_pointer()
    intp = n.type
    argv = cgutils.alloca_once(builder, char_p, size=len(pointers))
    stepv = cgutils.alloca_once(builder, intp, size=len(steps))
    for k, (p, s) in enumerate(zip(pointers, steps, strict=True)):
        builder.store(builder.bitcast(p, char_p), builder.gep(argv, [ir.Constant(intp, k)]))
        builder.store(s, builder.gep(stepv, [ir.Constant(intp, k)]))
    dims = cgutils.alloca_once_value(builder, n)
    fnty = ir.FunctionType(
        ir.VoidType(), [char_p.as_pointer(), intp.as_pointer(), intp.as_pointer(), char_p]
    )
    fn = builder.inttoptr(loop, fnty.as_pointer())
    builder.call(fn, [argv, dims, stepv, builder.inttoptr(data, char_p)])


def _float64_vector(t: Any) -> bool:
    return isinstance(t, types.Array) and t.ndim == 1 and t.dtype == types.float64


@intrinsic
def _unary(typingctx: Any, loop: Any, data: Any, x: Any, out: Any) -> Any:
    if not (_float64_vector(x) and _float64_vector(out) and out.mutable):
        return None
    sig = types.void(types.intp, types.intp, x, out)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        xa = context.make_array(signature.args[2])(context, builder, args[2])
        oa = context.make_array(signature.args[3])(context, builder, args[3])
        n = cgutils.unpack_tuple(builder, oa.shape, 1)[0]
        steps = [cgutils.unpack_tuple(builder, a.strides, 1)[0] for a in (xa, oa)]
        _loop_call(builder, args[0], args[1], n, [xa.data, oa.data], steps)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _binary(typingctx: Any, loop: Any, data: Any, x: Any, y: Any, out: Any) -> Any:
    if not (_float64_vector(x) and _float64_vector(y) and _float64_vector(out) and out.mutable):
        return None
    sig = types.void(types.intp, types.intp, x, y, out)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        arrays = [
            context.make_array(signature.args[k])(context, builder, args[k]) for k in (2, 3, 4)
        ]
        n = cgutils.unpack_tuple(builder, arrays[2].shape, 1)[0]
        steps = [cgutils.unpack_tuple(builder, a.strides, 1)[0] for a in arrays]
        _loop_call(builder, args[0], args[1], n, [a.data for a in arrays], steps)
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, nogil=True)
def call1(loop: int, data: int, x: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out[:] = f(x)`` by the loop at ``loop`` (with its ``data``); equal lengths."""
    if x.shape[0] != out.shape[0]:
        raise ValueError("call1: x and out differ in length")
    if loop == 0:
        raise ValueError("call1: no loop (address 0)")
    if out.shape[0]:
        _unary(loop, data, x, out)  # type: ignore[call-arg]  # the typing context is numba's


@numba.njit(cache=True, nogil=True)
def call2(loop: int, data: int, x: Any, y: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out[:] = f(x, y)`` by the loop at ``loop`` (with its ``data``); equal lengths."""
    if x.shape[0] != out.shape[0] or y.shape[0] != out.shape[0]:
        raise ValueError("call2: x, y and out differ in length")
    if loop == 0:
        raise ValueError("call2: no loop (address 0)")
    if out.shape[0]:
        _binary(loop, data, x, y, out)  # type: ignore[call-arg]  # the typing context is numba's
