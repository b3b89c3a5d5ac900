"""Entry point of the ``hdt`` console script.

Every subcommand is registered once, in :data:`COMMANDS`, as the module that
implements it. A command module defines ``add_arguments(parser)`` and
``run(args, ctx) -> dict``; the returned dict is the summary (``--json`` prints
it on stdout). Only the invoked command's options are built (they come from
its parameter dataclass, whose module may be heavy), so ``hdt --help`` loads
no stage; modules import their heavy dependencies inside functions.

Exit codes: 0 success; 2 bad input or usage (one line ``error: <file>: <problem>``,
a parameter shown as its flag ``error: --keep: <problem>``, no traceback);
1 internal error; 130 interrupted.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import gc
import importlib
import json
import os
import sys
import traceback
from collections.abc import Iterable, Iterator
from types import ModuleType

from .. import __version__
from ..errors import HdtError, NotImplementedStage
from ..threads import one_blas_thread_at_load, one_blas_thread_for_command
from . import options
from .context import Context

#: subcommand -> (module, one-line help). The single place commands are registered.
COMMANDS: dict[str, tuple[str, str]] = {
    "capture": (
        "hdt_pipeline.cli.capture",
        "render a procedural material under every condition of a grid",
    ),
    "ingest": (
        "hdt_pipeline.cli.ingest",
        "calibrated captures (any OCIO colour space; a Bonn .zip or .btf) into a store",
    ),
    "export": (
        "hdt_pipeline.cli.export",
        "one condition (captured or synthesized) out as an image, or the store as a factorized"
        " UBO2014 .btf",
    ),
    "analyze": (
        "hdt_pipeline.cli.analyze",
        "rank conditions by importance, build synthesis features",
    ),
    "synthesize": ("hdt_pipeline.cli.synthesize", "synthesize a BTF tile of any size (source map)"),
    "map": ("hdt_pipeline.cli.map", "clean, unwrap and map a mesh; write the OpenUSD asset"),
    "bake": (
        "hdt_pipeline.cli.bake",
        "bake the BTF seen by the asset's camera and light into a texture",
    ),
    "package": (
        "hdt_pipeline.cli.package",
        "package an asset as .usdz, or its BTF as textures with an OSL shader",
    ),
    "render": ("hdt_pipeline.cli.render", "reference CPU rendering of an asset"),
    "view": (
        "hdt_pipeline.cli.view",
        "a self-contained WebGL2 page to turn the material under the light",
    ),
    "run": (
        "hdt_pipeline.cli.run",
        "run a pipeline file, skipping stages whose inputs did not change",
    ),
    "demo": ("hdt_pipeline.cli.demo", "the built-in default end to end"),
    "bench": ("hdt_pipeline.cli.bench", "benchmarks of every stage: time against error"),
    "check": ("hdt_pipeline.cli.check", "verify a store's structure and checksums"),
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


def _load(name: str) -> ModuleType | None:
    module = COMMANDS[name][0]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None
        raise


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The ``hdt`` parser; only ``commands`` (default: all) get their options."""
    populate = set(COMMANDS if commands is None else commands)
    parser = _Parser(
        prog="hdt", description="hdt_pipeline: measured materials from capture to a shaded asset"
    )
    parser.add_argument("--version", action="version", version=f"hdt_pipeline {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
        mod = _load(name) if name in populate else None
        if mod is None:
            p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        else:
            mod.add_arguments(p)
            options.record_flags(p)
    return parser


def _print_summary(summary: dict, as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
        return
    for key, value in summary.items():
        if isinstance(value, dict | list):
            value = json.dumps(value, default=str)
        sys.stdout.write(f"{key}: {value}\n")


#: the exit code of the command, once :func:`main` ran one as the program (no ``argv``)
_PROGRAM_EXIT: list[int] = []
#: Collections of the middle generation between two of the oldest (Python's default: 10).
#: A command's imports leave 100,000+ long-lived objects, none of them garbage, which
#: every collection of the oldest generation walks: two or three during a command's
#: imports, 50-90 ms each (#16). Cycles that outlive two younger collections wait longer.
OLDEST_GENERATION_EVERY = 100


def _end_process() -> None:
    """End the process at once after ``hdt`` ran a command: no interpreter finalization.

    Registered on import, before numba and the libraries register theirs, so it runs
    last of the exit handlers: the command's threads are joined by then, its files
    written, closed and renamed, the other handlers run. Finalization would only free
    the 100,000+ objects the libraries' imports made, its collector's passes over them
    costing 0.3-0.7 s of every command (#16), memory the system takes back anyway.
    (Freezing the collector instead leaves OpenImageIO's objects alive, and its binding
    library reports them as leaks on stderr.)
    """
    if _PROGRAM_EXIT:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(_PROGRAM_EXIT[0])


atexit.register(_end_process)


def main(argv: list[str] | None = None) -> int:
    """Run ``hdt ARGV`` and return its exit code.

    Without ``argv`` this is the program (the process's arguments): its oldest
    generation of objects is collected less often (:data:`OLDEST_GENERATION_EVERY`),
    and the process ends without the interpreter's finalization once it exits
    (:func:`_end_process`).
    """
    if argv is None:
        young, middle, _ = gc.get_threshold()
        gc.set_threshold(young, middle, OLDEST_GENERATION_EVERY)
    code = _command(sys.argv[1:] if argv is None else list(argv))
    if argv is None:
        _PROGRAM_EXIT.append(code)
    return code


#: command -> the stage kinds under which the jit manifest records the kernels it calls:
#: on a first run a helper process compiles them beside it (:mod:`hdt_pipeline.pipeline.warmup`).
#: ``render`` and ``bake`` call kernels the demo's ``map`` stage compiled first; ``ingest``
#: is not here: its fast path imports no numba, which the check would import.
_KERNEL_KINDS = {
    "capture": ["capture"],
    "analyze": ["analyze"],
    "synthesize": ["synthesize"],
    "map": ["map"],
    "render": ["map"],
    "bake": ["map"],
}


@contextlib.contextmanager
def _kernels_ahead(command: str) -> Iterator[None]:
    """On a cold numba cache, compile the command's recorded kernels in a helper process too."""
    kinds = _KERNEL_KINDS.get(command)
    if kinds is None:
        yield
        return
    from ..pipeline import warmup

    with warmup.ahead(kinds) as reached:
        reached(kinds[0])
        yield


def _command(argv: list[str]) -> int:
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser([command] if command in COMMANDS else [])
    args = parser.parse_args(argv)
    ctx = Context(json=args.json)
    one_blas_thread_at_load()
    try:
        mod = _load(args.command)
        if mod is None:
            raise NotImplementedStage(f"hdt {args.command}: this stage is not implemented yet")
        # held by this (the main) thread for the whole command, so that no worker
        # thread's limit can lift it while another computes (hdt_pipeline/threads.py)
        with one_blas_thread_for_command(), _kernels_ahead(args.command):
            summary = mod.run(args, ctx)
        _print_summary(summary or {}, args.json)
        return 0
    except HdtError as exc:  # InputError (exit 2) and the other deliberate errors
        sys.stderr.write(f"error: {options.describe(exc, args)}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except BrokenPipeError:  # the reader of stdout went away (e.g. `| head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # an internal error: a bug
        if os.environ.get("HDT_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(
            f"internal error: {type(exc).__name__}: {exc} (set HDT_DEBUG=1 for the traceback)\n"
        )
        return 1
    finally:
        ctx.close()


if __name__ == "__main__":
    raise SystemExit(main())
