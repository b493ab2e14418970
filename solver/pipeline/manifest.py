"""Manifests: what made a stage's folder, and whether the folder still holds it.

Each stage folder has ``manifest.json``: the hash of the stage's inputs (the canonical scenario,
its resolved settings, the package version and source code, and the *result hash* of each stage
it requires), the result hash (of its deterministic outputs), the hash of every output, and the
wall time. A stage is up to date when its manifest's input hash equals the current one and every
output still has the hash the manifest recorded.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ..files import sha256_file


def digest(obj: Any) -> str:
    """SHA-256 of ``obj`` as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _code_digest() -> str:
    """SHA-256 of the package's own source: results made by other code are not reused."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


CODE_DIGEST = _code_digest()


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of a stage folder; None when it is missing or unreadable."""
    try:
        return json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


def outputs_intact(folder: Path, manifest: dict[str, Any]) -> bool:
    """Whether every output the manifest lists is in ``folder`` with the hash it recorded."""
    outputs = manifest.get("outputs")
    if not isinstance(outputs, dict) or not outputs:
        return False
    return all((folder / name).is_file() and sha256_file(folder / name) == d for name, d in outputs.items())
