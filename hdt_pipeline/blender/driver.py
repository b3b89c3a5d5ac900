"""Driving Blender from the project's Python: a subprocess with Blender's own interpreter.

Blender (the ``bpy`` wheel, ``make blender-venv``, or any Blender's Python)
runs with its own numpy (< 2, beside the project's numpy 2), as a user's
Blender runs the add-on; the tests and ``hdt bench blender`` use this module.
``HDT_BLENDER_PYTHON`` names the interpreter (default: ``.venv-blender`` of the
checkout).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np

from ..images import read_image

BLENDER_DIR = Path(__file__).resolve().parent
REPO = BLENDER_DIR.parents[1]
RENDER_SCRIPT = BLENDER_DIR / "render_asset.py"


def blender_python() -> Path:
    """The Python with ``bpy``: ``HDT_BLENDER_PYTHON``, else the checkout's ``.venv-blender``."""
    return Path(os.environ.get("HDT_BLENDER_PYTHON", REPO / ".venv-blender" / "bin" / "python"))


def why_not() -> str:
    """Why Blender cannot run here ("" when it can)."""
    py = blender_python()
    if not py.is_file():
        return f"no Blender Python at {py} (run `make blender-venv`)"
    r = subprocess.run(
        [str(py), "-c", "import bpy"], capture_output=True, text=True, env=_env(), check=False
    )
    return "" if r.returncode == 0 else f"bpy does not import in {py}: {r.stderr.strip()[-200:]}"


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def run_blender(*args: str | Path, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run ``blender_python() ARGS`` (text output, not checked)."""
    return subprocess.run(
        [str(blender_python()), *map(str, args)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=timeout,
        check=False,
    )


def blender_json(script: str | Path, *args: str | Path) -> dict:
    """Run a bpy ``script ARGS``; the JSON of its last ``HDT_RESULT {json}`` line, plus ``log``."""
    r = run_blender(script, *args)
    lines = [x for x in r.stdout.splitlines() if x.startswith("HDT_RESULT ")]
    if r.returncode != 0 or not lines:
        raise RuntimeError(f"Blender failed on {script} {args}: {(r.stdout + r.stderr)[-2000:]}")
    result = json.loads(lines[-1][len("HDT_RESULT ") :])
    result["log"] = r.stdout + r.stderr
    return result


def blender_render(asset: Path, out: Path, *options: str) -> dict:
    """Import ``asset`` into Blender and render it (``render_asset.py``); its JSON result."""
    return blender_json(RENDER_SCRIPT, asset, out, *options)


def compare(blender_exr: Path, reference_exr: Path) -> dict:
    """Relative RMSE and per-channel mean ratio over the pixels both images cover."""
    a, b = read_image(blender_exr), read_image(reference_exr)
    covered = (a[..., 3] > 0.999) & (b[..., 3] > 0.999)
    x, y = a[covered, :3].astype(np.float64), b[covered, :3].astype(np.float64)
    return {
        "covered": int(covered.sum()),
        "covered_either": int(((a[..., 3] > 0.5) | (b[..., 3] > 0.5)).sum()),
        "relative_rmse": float(np.sqrt(np.mean((x - y) ** 2)) / np.sqrt(np.mean(y**2))),
        "mean_ratio": (x.mean(axis=0) / y.mean(axis=0)).tolist(),
    }


def move_camera(asset: Path, out: Path, eye, target) -> Path:
    """A layer over ``asset`` (a sublayer) whose camera sits at ``eye`` looking at ``target``."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    from ..asset import contract
    from ..asset.scene import look_at

    base = Usd.Stage.Open(str(asset))
    stage = Usd.Stage.CreateNew(str(out))
    stage.GetRootLayer().subLayerPaths.append(os.path.relpath(asset, out.parent))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(base))
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(base))
    stage.SetDefaultPrim(stage.OverridePrim(contract.ROOT))
    cam = stage.OverridePrim(contract.CAMERA)
    attr = cam.CreateAttribute("xformOp:transform", Sdf.ValueTypeNames.Matrix4d)
    attr.Set(Gf.Matrix4d(look_at(eye, target, (0.0, 1.0, 0.0)).tolist()))
    stage.GetRootLayer().Save()
    return out
