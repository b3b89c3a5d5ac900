"""Each command imports what it uses: help loads no heavy library, a stage no other stage.

Every check runs in a fresh interpreter and reads ``sys.modules`` after the import
(never a clock): ``hdt --help`` and ``hdt CMD --help`` build their options from the
parameter dataclasses and registries alone, and a stage's module loads its own
libraries and nothing of the stages it does not call.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_ingest_support import random_images, write_capture
from test_synthesis import blob_texels, make_store

from hdt_pipeline.cli.main import COMMANDS
from hdt_pipeline.halfbits import HALF_NATIVE

REPO = Path(__file__).resolve().parents[1]
#: What no help may import: the numeric, storage, USD, image, colour and mesh libraries.
HEAVY = (
    "numba",
    "scipy",
    "zarr",
    "pxr",
    "matplotlib",
    "OpenImageIO",
    "PyOpenColorIO",
    "xatlas",
    "pymeshlab",
    "dask",
    "distributed",
)
STAGES = ("capture", "ingest", "export", "analysis", "synthesis", "mapping", "render")

MODULES = """
import json, sys
{code}
print(json.dumps(sorted(sys.modules)))
"""
HELP = """
from hdt_pipeline.cli.main import main
try:
    main({argv!r})
except SystemExit:
    pass
"""


def imported(code: str) -> tuple[set[str], str]:
    """The modules loaded by ``code`` in a fresh interpreter, and what it printed before."""
    path = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    proc = subprocess.run(
        [sys.executable, "-c", MODULES.format(code=code)],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        check=True,
    )
    *before, last = proc.stdout.rstrip("\n").split("\n")
    return set(json.loads(last)), "\n".join(before)


def loaded(modules: set[str], name: str) -> bool:
    """True when ``name`` (a package or module) or any module below it was imported."""
    return any(m == name or m.startswith(name + ".") for m in modules)


@pytest.mark.parametrize(
    "argv", [["--help"]] + [[name, "--help"] for name in COMMANDS], ids=" ".join
)
def test_help_imports_no_heavy_library(argv):
    modules, out = imported(HELP.format(argv=argv))
    assert out.startswith(f"usage: hdt {argv[0] if len(argv) > 1 else ''}".rstrip())
    assert [lib for lib in HEAVY if loaded(modules, lib)] == []


def test_a_command_help_imports_no_stage_module():
    """``hdt synthesize --help`` reads the parameters and the registry, no implementation."""
    modules, _ = imported(HELP.format(argv=["synthesize", "--help"]))
    assert "hdt_pipeline.synthesis.registry" in modules
    assert not loaded(modules, "hdt_pipeline.synthesis.synthesize")
    assert not loaded(modules, "hdt_pipeline.synthesis.quilt")


#: stage module -> what importing it must not import besides the other stages: the
#: asset contract where no USD is read or written, and the libraries of work it does not
#: do (matplotlib only where a picture is drawn, and imported there: the analysis'
#: importance.png imports it in the thread that draws it; the readers of zip archives
#: and .btf files only where one is ingested; numba only for the kernels of a large ingest).
STAGE_IMPORTS = {
    "hdt_pipeline.capture.writer": ("hdt_pipeline.asset", "pxr", "matplotlib", "zarr"),
    "hdt_pipeline.ingest.stage": (
        "hdt_pipeline.asset",
        "pxr",
        "matplotlib",
        "scipy.spatial",
        "hdt_pipeline.formats",  # a zip's or a .btf's reader, imported where one is read
        "PIL",
        "numba",
    ),
    "hdt_pipeline.export.stage": ("hdt_pipeline.asset", "pxr", "matplotlib", "numba"),
    "hdt_pipeline.analysis.analyze": (
        "hdt_pipeline.asset",
        "pxr",
        "OpenImageIO",
        "scipy.stats",
        "scipy.spatial",
        "matplotlib",
    ),
    "hdt_pipeline.synthesis.synthesize": ("hdt_pipeline.asset", "pxr", "matplotlib", "scipy.stats"),
    "hdt_pipeline.mapping.map": ("matplotlib",),
    "hdt_pipeline.mapping.bake_asset": ("matplotlib", "xatlas", "pymeshlab"),
    "hdt_pipeline.render.render": ("matplotlib", "xatlas", "pymeshlab"),
}


@pytest.mark.parametrize("module", sorted(STAGE_IMPORTS))
def test_a_stage_imports_no_other_stage(module):
    modules, _ = imported(f"import {module}")
    own = module.split(".")[1]
    assert module in modules
    others = [f"hdt_pipeline.{stage}" for stage in STAGES if stage != own]
    assert [name for name in others if loaded(modules, name)] == []
    assert [name for name in STAGE_IMPORTS[module] if loaded(modules, name)] == []


#: ``hdt synthesize --method M`` -> the SciPy packages it must not import: the quilting search
#: calls SciPy's compiled pocketfft without scipy.fft, the metrics use numpy.fft, the hybrid's
#: seams and a lattice's remedy no scipy.ndimage (the remedy of another exemplar measures
#: copies with it: the runs below pass ``--reuse 0``); pixel and hybrid do search a k-d tree.
SYNTHESIZE_IMPORTS = {
    "quilt": ("scipy.fft", "scipy.ndimage", "scipy.spatial", "scipy.special"),
    # the graph-cut seams' repetition penalty finds the distinctive blocks with scipy.ndimage
    "hybrid": ("scipy.fft",),
    "pixel": ("scipy.fft", "scipy.ndimage"),
}


@pytest.fixture(scope="module")
def blob_store(tmp_path_factory) -> Path:
    return make_store(tmp_path_factory.mktemp("imports") / "blobs.hdt", blob_texels())


@pytest.mark.parametrize("method", sorted(SYNTHESIZE_IMPORTS))
def test_synthesize_imports_only_the_scipy_it_calls(method, blob_store):
    patches = ["--patch", "12", "--overlap", "4", "--reuse", "0"] if method != "pixel" else []
    argv = ["synthesize", str(blob_store), "--size", "40", "--method", method, *patches]
    modules, out = imported(f"from hdt_pipeline.cli.main import main\nmain({argv!r})")
    assert f"group: synthesis/{method}" in out
    assert [name for name in SYNTHESIZE_IMPORTS[method] if loaded(modules, name)] == []
    if method == "quilt":  # numba's BLAS check finds the one extension preloaded (numba_blas)
        assert "scipy.linalg" not in modules


@pytest.mark.parametrize("threshold", [None, 0])
def test_a_small_ingest_converts_its_halves_without_numba(tmp_path, threshold):
    """Below ``halfpath.KERNEL_VALUES`` the half fast path runs in numpy; at or above it,
    on numba's kernels (the threshold lowered to 0 here)."""
    src = write_capture(tmp_path / "cap", random_images(np.random.default_rng(3), 3))
    argv = ["ingest", str(src), "--out", str(tmp_path / "s.hdt")]
    lower = "" if threshold is None else f"halfpath.KERNEL_VALUES = {threshold}\n"
    code = f"from hdt_pipeline.ingest import halfpath\n{lower}"
    modules, out = imported(f"{code}from hdt_pipeline.cli.main import main\nmain({argv!r})")
    assert "conditions: 3" in out
    assert loaded(modules, "numba") == (threshold == 0 and HALF_NATIVE)


def test_planning_and_stamping_a_run_import_no_numpy():
    """``hdt run`` with nothing changed plans and stamps without the numeric libraries."""
    code = (
        "from hdt_pipeline.pipeline.config import load_pipeline\n"
        "from hdt_pipeline.pipeline.runner import stamps\n"
        "print(len(stamps(load_pipeline('examples/demo.toml'))))"
    )
    modules, out = imported(code)
    assert int(out) == 6
    assert [lib for lib in ("numpy", *HEAVY) if loaded(modules, lib)] == []
