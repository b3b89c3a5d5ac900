"""Parameters of the compute engine (``--scheduler``, the pipeline file's ``[compute]``).

Light: the command line builds its options from :class:`ComputeParams`
without importing Dask. Where work runs never enters a store's provenance:
every engine writes the same bytes.
"""

from __future__ import annotations

from ..errors import ParameterError
from ..params import param, parameters, validate_fields

#: The engines that need no address; ``threads`` and ``processes`` take ``:N`` workers.
LOCAL_ENGINES = ("inprocess", "threads", "processes")


def parse_scheduler(value: str) -> tuple[str, int | str | None]:
    """``(kind, arg)`` of a scheduler spec: ``("inprocess", None)``, ``("threads", N or None)``,
    ``("processes", N or None)`` or ``("address", "tcp://host:port")``.

    Raises
    ------
    ParameterError : field ``scheduler``, naming what is accepted.
    """
    if "://" in value:
        return "address", value
    kind, _, count = value.partition(":")
    if kind in LOCAL_ENGINES and (not count or kind != "inprocess"):
        if not count:
            return kind, None
        if count.isdigit() and 1 <= int(count) <= 256:
            return kind, int(count)
    raise ParameterError(
        "scheduler",
        "expected inprocess, threads[:N], processes[:N] (N in [1, 256]) or a dask.distributed "
        f"scheduler address such as tcp://host:8786, got {value!r}",
        value=value,
    )


@parameters
class ComputeParams:
    """Where the data-parallel work of a stage runs (:func:`hdt_pipeline.compute.session`)."""

    scheduler: str = param(
        "inprocess",
        "where the data-parallel work runs: inprocess (no Dask), threads[:N] or processes[:N] "
        "(a local Dask cluster), or a dask.distributed scheduler address (tcp://host:8786)",
        metavar="SPEC",
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        parse_scheduler(self.scheduler)
