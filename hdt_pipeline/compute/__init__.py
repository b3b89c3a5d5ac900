"""Where the data-parallel work of the stages runs: in this process, or on Dask.

A stage hands the engine a picklable function and its items (batches of
images, blocks of texels) and consumes the results in order, reducing them as
they arrive (:meth:`Engine.map`); at most ``window`` results are in flight, so
memory stays bounded by the stage's chunks. The engine is chosen once per
command (``--scheduler``) or pipeline (``[compute]``) by :func:`session` and
found by the stages with :func:`current`:

``inprocess``        the default: the stage's own threads, Dask never imported
``threads[:N]``      a local ``dask.distributed`` cluster of N threads in this process
``processes[:N]``    a local cluster of N worker processes (one thread each)
``tcp://host:port``  an existing ``dask.distributed`` scheduler

A task lost with its worker is rerun by Dask on another worker (its
``allowed-failures``); a task that keeps failing fails the stage, whose
writers then remove their temporaries (``atomic.py``): no partial store.
"""

from __future__ import annotations

from .engine import Engine, InProcess, current, session
from .params import ComputeParams, parse_scheduler

__all__ = ["ComputeParams", "Engine", "InProcess", "current", "parse_scheduler", "session"]
