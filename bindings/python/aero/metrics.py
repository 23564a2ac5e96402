"""`Metrics`: the results of a wind-tunnel evaluation as a read-only Python object."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from . import _abi

#: Field names of `AeroMetrics`, in header order.
FIELDS = tuple(name for name, *_ in _abi.AeroMetrics._fields_)


class Metrics:
    """One evaluation's metrics; attributes are the fields of `AeroMetrics`.

    Forces in N, energies in J, areas in m², times in s, `heightmap_sum` in voxel units,
    counts as ints.
    """

    __slots__ = FIELDS

    if TYPE_CHECKING:
        # The fields follow the header (FIELDS); each is a float or, for counts, an int.
        def __getattr__(self, name: str) -> float: ...

    def __init__(self, raw: "_abi.AeroMetrics"):
        for name in FIELDS:
            object.__setattr__(self, name, getattr(raw, name))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Metrics is read-only")

    def as_dict(self) -> dict[str, Any]:
        """The metrics as a plain dict (JSON-ready)."""
        return {name: getattr(self, name) for name in FIELDS}

    @classmethod
    def from_dict(cls, fields: dict[str, Any]) -> "Metrics":
        """Metrics from `as_dict()`'s output (every field of `AeroMetrics`)."""
        return cls(_abi.AeroMetrics(**{name: fields[name] for name in FIELDS}))

    def __reduce__(self) -> tuple[Any, ...]:
        # Picklable (to and from other processes, e.g. Ray workers) through its fields.
        return (Metrics.from_dict, (self.as_dict(),))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Metrics) and self.as_dict() == other.as_dict()

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items())
        return f"Metrics({inner})"
