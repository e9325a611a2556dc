"""The kernels' view of the workspace: ``w[b, x]`` without numba's negative-index fix-up.

numba indexes an array with a signed integer by first turning a negative index into one from
the end (``x + shape`` when ``x < 0``). The kernels index their run's row at offsets read from
the table, which the compiler cannot prove non-negative, so every load and store in their inner
loops carried that test (four more instructions; a 12×8 product took twice as long). A
:data:`rows_type` value is the workspace's data pointer and row width: ``w[b, x]`` is the
element x of row b, read or written in place, nothing else (no slices, no negative indices,
no bounds check, as numba's arrays without ``boundscheck``). The arithmetic is unchanged.
Compiled with bounds checking on (``NUMBA_BOUNDSCHECK=1``), ``w[b, x]``
raises IndexError outside the workspace's runs × width, as numba's arrays do.
"""

from __future__ import annotations

import operator

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, models, overload, register_model


class RowsType(types.Type):
    """numba type of a C-ordered float64 (runs × width) workspace seen by :func:`rows`."""

    def __init__(self):
        super().__init__(name="KernelRows")


rows_type = RowsType()


@register_model(RowsType)
class _RowsModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        members = [
            ("data", types.CPointer(types.float64)),
            ("runs", types.intp),
            ("width", types.intp),
        ]
        super().__init__(dmm, fe_type, members)


@intrinsic
def rows(typingctx, array):
    """The workspace ``array`` (C-ordered float64, 2-d) as the kernels index it."""
    if not (
        isinstance(array, types.Array)
        and array.ndim == 2
        and array.dtype == types.float64
        and array.layout == "C"
    ):
        return None

    def codegen(context, builder, signature, args):
        view = context.make_array(signature.args[0])(context, builder, args[0])
        out = cgutils.create_struct_proxy(rows_type)(context, builder)
        out.data = view.data
        out.runs, out.width = cgutils.unpack_tuple(builder, view.shape)
        return out._getvalue()

    return rows_type(array), codegen


def _element(context, builder, signature, args):
    # The address of element (b, x): data + b * width + x, as a pointer to float64.
    view = cgutils.create_struct_proxy(rows_type)(context, builder, value=args[0])
    b = context.cast(builder, args[1], signature.args[1], types.intp)
    x = context.cast(builder, args[2], signature.args[2], types.intp)
    if context.enable_boundscheck:
        cgutils.do_boundscheck(context, builder, b, view.runs, 0)
        cgutils.do_boundscheck(context, builder, x, view.width, 1)
    return builder.gep(view.data, [builder.add(builder.mul(b, view.width), x)])


@intrinsic
def _load(typingctx, w, b, x):
    def codegen(context, builder, signature, args):
        return builder.load(_element(context, builder, signature, args))

    return types.float64(w, b, x), codegen


@intrinsic
def _store(typingctx, w, b, x, value):
    def codegen(context, builder, signature, args):
        v = context.cast(builder, args[3], signature.args[3], types.float64)
        builder.store(v, _element(context, builder, signature, args))
        return context.get_dummy_value()

    return types.none(w, b, x, value), codegen


def _two_integers(index) -> bool:
    return (
        isinstance(index, types.BaseTuple)
        and len(index) == 2
        and all(isinstance(i, types.Integer) for i in index)
    )


@overload(operator.getitem)
def _getitem(w, index):
    if isinstance(w, RowsType) and _two_integers(index):

        def impl(w, index):
            return _load(w, index[0], index[1])

        return impl
    return None


@overload(operator.setitem)
def _setitem(w, index, value):
    if isinstance(w, RowsType) and _two_integers(index) and isinstance(value, types.Number):

        def impl(w, index, value):
            _store(w, index[0], index[1], value)

        return impl
    return None


__all__ = ["RowsType", "rows", "rows_type"]
