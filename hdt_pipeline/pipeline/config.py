"""Pipeline files (TOML, schema ``hdt.pipeline/1``) and the stage plan built from them.

A pipeline file declares materials (each captured procedurally or read from a
capture manifest, then ingested, analyzed and synthesized), one scene (a mesh,
the material bound to it, camera and lights) and the render settings. The
plan holds only what the scene needs: materials not bound in the scene are
listed as skipped and never processed.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path
from typing import Any

from .. import __version__
from ..compute.params import ComputeParams
from ..errors import InputError, ParameterError, SchemaError
from ..hashing import hash_json
from ..schemas import schema_dir, validate
from ..store import groups

#: The run state of a work folder (``hdt run``'s stamps, :mod:`.runner`).
STATE_FILE = ".hdt-run.json"
#: Its key for the digest of the last pipeline document that passed the schema.
VALIDATED_KEY = "validated-document"

#: Stage kinds in pipeline order (``--force KIND`` reruns from a kind on).
STAGE_KINDS = ("capture", "ingest", "analyze", "synthesize", "map", "render")


@dataclasses.dataclass(frozen=True)
class Stage:
    """One stage of a plan.

    Attributes
    ----------
    key : unique name, e.g. ``"towel/ingest"`` or ``"render"``
    kind : one of :data:`STAGE_KINDS`
    params : the stage's parameters, paths resolved (JSON-ready)
    deps : keys of the stages whose outputs this one reads
    inputs : external files whose content feeds the stage's stamp
    outputs : paths that must exist for a cached result to count
    section : the table of the pipeline file the parameters come from, e.g.
        ``"materials.towel.analyze"`` (errors name its keys)
    watched : external files whose size and modification time feed the stamp:
        the images a capture manifest lists (thousands of them, too many to
        hash on every run; a changed image changes its size or mtime, as make,
        ninja and DVC assume)
    """

    key: str
    kind: str
    params: dict[str, Any]
    deps: tuple[str, ...]
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]
    section: str
    watched: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Plan:
    """Stages in execution order, the work folder, the materials left out, and where the
    stages' data-parallel work runs (the ``[compute]`` table)."""

    path: Path
    workdir: Path
    stages: tuple[Stage, ...]
    skipped_materials: tuple[str, ...]
    compute: ComputeParams = dataclasses.field(default_factory=ComputeParams)
    #: :func:`document_digest` of the validated document (None: built from a dict)
    digest: str | None = None

    def stage(self, key: str) -> Stage:
        return next(s for s in self.stages if s.key == key)


def material_store(workdir: Path, material: str) -> Path:
    """Where a material's store lives in a run's work folder."""
    return workdir / "materials" / material / "store.hdt"


def load_pipeline(path: str | Path, workdir: str | Path | None = None) -> Plan:
    """Read, validate and plan a pipeline file.

    Parameters
    ----------
    path : the TOML file
    workdir : overrides the file's ``workdir`` (default: ``out`` beside the file)

    Raises
    ------
    InputError / SchemaError : unreadable TOML, schema violations, unknown bound material,
        missing input files.

    The schema check is skipped for a document equal (:func:`document_digest`) to
    the one the last ``hdt run`` in the same work folder checked.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "pipeline file not found")
    try:
        doc = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SchemaError(str(path), f"not valid TOML: {exc}") from None
    digest = document_digest(doc)
    if digest is None or digest not in validated_digests(path.parent.resolve(), doc, workdir):
        validate(doc, "pipeline", path, sep=".")
    return dataclasses.replace(plan_pipeline(doc, path, workdir), digest=digest)


def document_digest(doc: dict) -> str | None:
    """sha256 of a pipeline document with the schema and toolkit version it is checked by;
    None when the document holds a value JSON cannot (a TOML date, which the schema rejects)."""
    schema = (schema_dir() / "pipeline.schema.json").read_bytes()
    try:
        return hash_json({"doc": doc, "schema": schema.decode(), "version": __version__})
    except TypeError:
        return None


def work_folder(base: Path, doc: dict, workdir: str | Path | None) -> Path | None:
    """Where a run of ``doc`` (a pipeline file in ``base``) writes; None when its
    ``workdir`` is not even a string (the schema check then says so)."""
    if workdir is not None:
        return Path(workdir).resolve()
    where = doc.get("workdir", "out")
    return base / where if isinstance(where, str) else None


def validated_digests(base: Path, doc: dict, workdir: str | Path | None) -> tuple[str, ...]:
    """Digests (:func:`document_digest`) of the documents the last run in this work
    folder had validated, or () when there is none to trust.

    Only a document equal to one that passed the schema skips the check (the same
    document, schema and toolkit give the same verdict): an edited file is checked.
    """
    work = work_folder(base, doc, workdir)
    if work is None:
        return ()
    try:
        recorded = json.loads((work / STATE_FILE).read_text()).get(VALIDATED_KEY)
    except (OSError, ValueError, AttributeError):
        return ()
    return (recorded,) if isinstance(recorded, str) else ()


def listed_images(source: Path) -> tuple[str, ...]:
    """The images a capture manifest lists (``source`` a manifest, or a folder holding one).

    A folder of Bonn-named images has no list: the folder's own fingerprint
    (every file's size and mtime) covers them; a Bonn ``.zip`` or ``.btf`` is one file.
    """
    from ..ingest.manifest import MANIFEST_NAME

    manifest = source if source.is_file() else source / MANIFEST_NAME
    if not manifest.is_file() or manifest.suffix.lower() in (".zip", ".btf"):
        return ()
    # Only the names are needed here (to stat them): a well-formed list is read as
    # plain JSON, without the schema check of every entry that ingest does anyway
    # (16,129 entries: 30 ms instead of 1 s). Anything else gets the full parse,
    # whose error names the field.
    try:
        images = json.loads(manifest.read_bytes())["images"]
        names = [item["file"] for item in images]
    except (OSError, ValueError, KeyError, TypeError):
        names = None
    if names and all(isinstance(n, str) and n for n in names):
        # joined as strings: os.path.join costs more than the stat of each image
        base = str(manifest.parent).rstrip("/") + "/"
        return tuple(n if n.startswith("/") else base + n for n in names)
    from ..ingest.manifest import load_manifest

    return tuple(str(e.file) for e in load_manifest(manifest).entries)


def _file(base: Path, rel: str, pipeline: Path, field: str) -> Path:
    p = (base / rel).resolve()
    if not p.exists():
        raise InputError(str(pipeline), f"file not found: {rel}", field=field)
    return p


def plan_pipeline(doc: dict, path: Path, workdir: str | Path | None = None) -> Plan:
    """The stage plan of a validated pipeline document (see :func:`load_pipeline`)."""
    base = path.parent.resolve()
    work = work_folder(base, doc, workdir)
    scene = doc["scene"]
    bound = scene["material"]
    if bound not in doc["materials"]:
        raise InputError(
            str(path),
            f"material {bound!r} is not defined; defined: {', '.join(doc['materials'])}",
            field="scene.material",
        )
    mat = doc["materials"][bound]
    store = material_store(work, bound)
    mdir = store.parent
    stages: list[Stage] = []
    if "capture" in mat:
        cap_dir = mdir / "capture"
        stages.append(
            Stage(
                f"{bound}/capture",
                "capture",
                dict(mat["capture"]),
                (),
                (),
                (cap_dir,),
                f"materials.{bound}.capture",
            )
        )
        source, source_inputs, ingest_deps = cap_dir / "capture.json", (), (f"{bound}/capture",)
        listed: tuple[str, ...] = ()
    else:
        source = _file(base, mat["source"], path, f"materials.{bound}.source")
        source_inputs, ingest_deps = (source,), ()
        listed = listed_images(source)
    stages.append(
        Stage(
            f"{bound}/ingest",
            "ingest",
            {"source": str(source), **mat.get("ingest", {})},
            ingest_deps,
            source_inputs,
            (store,),
            f"materials.{bound}.ingest",
            listed,
        )
    )
    stages.append(
        Stage(
            f"{bound}/analyze",
            "analyze",
            dict(mat.get("analyze", {})),
            (f"{bound}/ingest",),
            (),
            (store / groups.ANALYSIS,),
            f"materials.{bound}.analyze",
        )
    )
    synth = dict(mat.get("synthesize", {}))
    synth.setdefault("name", "tile")
    stages.append(
        Stage(
            f"{bound}/synthesize",
            "synthesize",
            synth,
            (f"{bound}/analyze",),
            (),
            (store / groups.synthesis(synth["name"]),),
            f"materials.{bound}.synthesize",
        )
    )
    mesh = _file(base, scene["mesh"], path, "scene.mesh")
    map_inputs = [mesh]
    map_params = {k: v for k, v in scene.items() if k not in ("mesh", "material", "usd_scene")}
    if "usd_scene" in scene:
        usd_scene = _file(base, scene["usd_scene"], path, "scene.usd_scene")
        map_inputs.append(usd_scene)
        map_params["usd_scene"] = str(usd_scene)
    map_params.update(mesh=str(mesh), store=str(store), synthesis=synth["name"])
    asset = work / "asset.usda"
    stages.append(
        Stage(
            "map",
            "map",
            map_params,
            (f"{bound}/synthesize",),
            tuple(map_inputs),
            (asset,),
            "scene",
        )
    )
    render = dict(doc.get("render", {}))
    render["asset"] = str(asset)
    stages.append(
        Stage(
            "render",
            "render",
            render,
            ("map",),
            (),
            (work / "render.exr", work / "render.png"),
            "render",
        )
    )
    skipped = tuple(m for m in doc["materials"] if m != bound)
    try:
        compute = ComputeParams(**doc.get("compute", {}))
    except ParameterError as exc:
        raise InputError(str(path), exc.problem, field=f"compute.{exc.field}") from None
    return Plan(
        path=path, workdir=work, stages=tuple(stages), skipped_materials=skipped, compute=compute
    )
