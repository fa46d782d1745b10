"""The pytree rule, written once (DESIGN.md, after MJX's ``Model``/``Data``).

Every container of parameters or state is a frozen dataclass registered with
``jax.tree_util.register_dataclass``:

* a field declared with :func:`static` is metadata: hashed into the trace, so changing
  it recompiles (integrator choice, counts, names, enums);
* every other field is a pytree leaf and must hold a ``jax.Array`` (never a Python
  float), so it can be swept, vmapped and differentiated without recompiling.

Constructors (``from_fossen``, the TOML loaders) call :func:`check_leaves`, which
rejects a Python ``float``/``int`` in a leaf field with a ``TypeError`` naming the
field. The check is not in ``__post_init__`` because JAX rebuilds these classes with
arbitrary leaves (tracers, ``in_axes`` ints, optax masks) when it unflattens.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

__all__ = ["Array", "check_leaves", "pytree_dataclass", "replace", "static"]

Array = jax.Array
T = TypeVar("T")

_STATIC = "hippojax_static"


def static(default: Any = dataclasses.MISSING, **kwargs: Any) -> Any:
    """Declares a static (trace-changing, hashed) field of a :func:`pytree_dataclass`."""
    metadata = {**kwargs.pop("metadata", {}), _STATIC: True}
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def check_leaves(obj: Any) -> None:
    """Raises ``TypeError`` if a leaf field of ``obj`` holds a Python scalar."""
    for f in dataclasses.fields(obj):
        if f.metadata.get(_STATIC, False):
            continue
        value = getattr(obj, f.name)
        if isinstance(value, (bool, int, float, complex)):
            raise TypeError(
                f"{type(obj).__name__}.{f.name} = {value!r} is a Python scalar; leaf fields "
                "must be jax arrays (wrap it with jnp.asarray) or be declared static()"
            )


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Makes ``cls`` a frozen dataclass and registers it as a pytree (see module doc)."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    meta = [f.name for f in fields if f.metadata.get(_STATIC, False)]
    data = [f.name for f in fields if not f.metadata.get(_STATIC, False)]
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)
    return cls


def replace(obj: T, **changes: Any) -> T:
    """Functional update of a pytree dataclass (``dataclasses.replace``)."""
    return dataclasses.replace(obj, **changes)  # type: ignore[type-var]
