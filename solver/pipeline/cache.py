"""The stage cache that a sweep's variants share: a stage folder stored under its input hash, so
another variant with the same inputs copies it instead of computing it."""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path
from typing import Any

from ..files import AtomicDir
from .manifest import outputs_intact, read_manifest


def fetch(cache_dir: Path, stage: str, key: str, dest: Path) -> dict[str, Any] | None:
    """Copy the folder of ``stage`` made with inputs hash ``key`` from the cache to ``dest``;
    its manifest, or None when the cache does not hold it intact."""
    source = cache_dir / stage / key
    manifest = read_manifest(source)
    if manifest is None or manifest.get("inputs_hash") != key or not outputs_intact(source, manifest):
        return None
    with AtomicDir(dest) as tmp:
        for name in [*manifest["outputs"], "manifest.json"]:
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source / name, tmp / name)
    return manifest


def store(cache_dir: Path, stage: str, folder: Path) -> None:
    """Add the stage folder just computed to the cache (first writer wins)."""
    manifest = read_manifest(folder)
    if manifest is None:
        return
    dest = cache_dir / stage / manifest["inputs_hash"]
    if dest.exists():
        return
    tmp = dest.parent / f".{dest.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(folder, tmp)
        os.rename(tmp, dest)
    except OSError:  # another worker was first, or the disk is full: the cache is optional
        shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:  # interrupted mid-copy: no half copy left in the cache
        shutil.rmtree(tmp, ignore_errors=True)
        raise
