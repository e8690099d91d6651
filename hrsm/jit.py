"""numba, with its on-disk cache in a folder that can be written, for every compiled kernel.

The compiled code is cached on disk (``@njit(cache=True)``). numba writes the cache next to
the module that defines a kernel when its folder is writable, else in the user's cache
folder; when neither is writable (a read-only install in a container without a home),
:func:`numba_cache_dir` picks a writable folder and it is set before anything is compiled.
Every module with a kernel (:mod:`hrsm.geometry`, :mod:`hrsm.contact.kernel`) imports
``njit`` from here, so the choice is made once, before numba reads its configuration.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

__all__ = ["KernelStruct", "as_struct", "njit", "numba_cache_dir"]


def _writable(folder: Path) -> bool:
    """Whether files can be created in ``folder`` (created if missing)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def numba_cache_dir(
    package_dir: Path,
    environ: Mapping[str, str],
    writable: Callable[[Path], bool] = _writable,
) -> Path | None:
    """Where numba should cache the kernel, or None to let numba choose (the usual case).

    None when ``NUMBA_CACHE_DIR`` is set (the user chose) or when the package's
    ``__pycache__`` is writable (numba's in-tree cache). Otherwise the first writable of the
    user cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``hrsm/numba``) and a
    per-user folder in the temporary directory.

    Args:
        package_dir: The folder of the package (its modules' ``__pycache__`` is tried first).
        environ: The environment (``os.environ``).
        writable: Predicate telling whether a folder can be written (for tests).

    Returns:
        The folder to set as numba's cache directory, or None.
    """
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    if writable(package_dir / "__pycache__"):
        return None
    home = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    user = Path(home) / "hrsm" / "numba"
    if writable(user):
        return user
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"hrsm-numba-{uid}"


_CACHE_DIR = numba_cache_dir(Path(__file__).resolve().parent, os.environ)
if _CACHE_DIR is not None:
    os.environ["NUMBA_CACHE_DIR"] = str(_CACHE_DIR)  # before numba reads its configuration

import numba  # noqa: E402  (after the cache folder is chosen)
from numba import literally, njit  # noqa: E402

if _CACHE_DIR is not None:
    numba.config.CACHE_DIR = str(_CACHE_DIR)  # numba may have been imported already


# --------------------------------------------------------------------------------------------
# (Params, Work): a NamedTuple's fields behind one pointer
# --------------------------------------------------------------------------------------------
from numba import types  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.core.extending import intrinsic  # noqa: E402
from numba.experimental import structref  # noqa: E402
from numba.experimental.jitclass.base import imp_dtor  # noqa: E402


@structref.register
class KernelStructType(types.StructRef):
    """numba's type of a :class:`KernelStruct`: one field per field of the NamedTuple."""

    def preprocess_fields(self, fields):
        """Literal types widened (a struct's field holds any value of its type)."""
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelStruct(structref.StructRefProxy):
    """A law's ``Params`` or ``Work`` as the compiled step receives it: one boxed pointer.

    Made by :func:`as_struct` from a NamedTuple; its arrays are the NamedTuple's (no copy),
    so Python reads and writes them through the NamedTuple, and the kernel through this.
    Passing one struct costs numba one unboxing, where the same fields as separate arguments
    cost one each (the reason kernels take ``(params, work, …)`` rather than long lists).
    """


structref.define_boxing(KernelStructType, KernelStruct)


@intrinsic
def _struct_of(typingctx, fields, names):
    """A new struct of the tuple ``fields``' values named by the literal ``names`` ("a,b,…").

    Arrays are shared, not copied. The values come as a plain tuple and the names as a
    string literal so that the cached signature holds numba types only: a NamedTuple class in
    it would be pickled into the on-disk cache index by its module, and a process that cannot
    import that module (a test's, a user script's) could not load the index.
    """
    if not isinstance(fields, types.BaseTuple) or not isinstance(names, types.StringLiteral):
        return None
    field_names = names.literal_value.split(",")
    if len(field_names) != len(fields.types):
        return None
    struct_type = KernelStructType(list(zip(field_names, fields.types, strict=True)))

    def codegen(context, builder, signature, args):
        data_type = struct_type.get_data_type()
        alloc_type = context.data_model_manager[data_type].get_value_type()
        meminfo = context.nrt.meminfo_alloc_dtor(
            builder,
            context.get_constant(types.uintp, context.get_abi_sizeof(alloc_type)),
            imp_dtor(context, builder.module, struct_type),
        )
        pointer = builder.bitcast(
            context.nrt.meminfo_data(builder, meminfo), alloc_type.as_pointer()
        )
        builder.store(cgutils.get_null_value(alloc_type), pointer)
        data = cgutils.create_struct_proxy(data_type)(context, builder, ref=pointer)
        for index, (name, typ) in enumerate(zip(field_names, fields.types, strict=True)):
            field_type = struct_type.field_dict[name]
            value = context.cast(builder, builder.extract_value(args[0], index), typ, field_type)
            context.nrt.incref(builder, field_type, value)
            setattr(data, name, value)
        struct = context.make_helper(builder, struct_type)
        struct.meminfo = meminfo
        return struct._getvalue()

    return struct_type(fields, names), codegen


@njit(cache=True)
def _as_struct(fields, names):
    return _struct_of(fields, literally(names))


def as_struct(fields: object) -> KernelStruct:
    """The compiled form of a law's ``Params`` or ``Work`` NamedTuple (its fields by name).

    Every field must have a numba type (arrays, numbers, bools). The struct shares the
    NamedTuple's arrays: a kernel writing ``work.integral[0]`` is seen in
    ``work_tuple.integral[0]``. Scalar fields are copied, so run-time scalar state lives in
    arrays (shape (1,)). The kernels also accept the NamedTuple itself (slower per call), which
    is how the numpy references in ``tests/reference`` are held to them.

    Args:
        fields: A NamedTuple instance (a law's ``Params`` or ``Work``).

    Returns:
        The :class:`KernelStruct`, compiled once per NamedTuple type (cached on disk).
    """
    if not (isinstance(fields, tuple) and hasattr(fields, "_fields")):
        raise TypeError(f"as_struct takes a NamedTuple, not {type(fields).__name__}")
    return _as_struct(tuple(fields), ",".join(fields._fields))
