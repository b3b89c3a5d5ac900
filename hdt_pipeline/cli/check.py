"""``hdt check STORE``: verify structure, schema and checksums of a store."""

from __future__ import annotations

import argparse

from ..errors import StoreError
from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", help="the .hdt store to verify")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..store import check_store

    findings = check_store(args.store)
    errors = [f for f in findings if f.level == "error"]
    for f in findings[1:] if errors and findings[0] is errors[0] else findings:
        ctx.info(f"{f.level}: {f.where}: {f.message}")
    if errors:
        first = errors[0]
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise StoreError(first.where, first.message + more)
    return {"store": args.store, "ok": True, "warnings": len(findings)}
