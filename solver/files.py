"""Files of every stage: CSV and JSON written to round-trip, npz, atomic stage folders, hashes."""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .errors import ArtifactError


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """CSV with round-trip floats and ``\\n`` line ends."""
    text = df.to_csv(index=False, lineterminator="\n")
    path.write_text(text, encoding="utf-8")


def read_csv(path: Path, **kwargs: Any) -> pd.DataFrame:
    if not path.exists():
        raise ArtifactError(f"{path}: missing artifact")
    try:
        return pd.read_csv(path, keep_default_na=False, **_ROUND_TRIP, **kwargs)
    except (ValueError, pd.errors.ParserError) as exc:
        raise ArtifactError(f"{path}: unreadable artifact ({exc})") from None


# pandas 3 parses floats exactly by default and deprecates the option that pandas 2 needs.
_ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


def write_json(obj: Any, path: Path) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


class AtomicDir:
    """A stage folder written whole or not at all.

    ``with AtomicDir(final) as tmp: ...write into tmp...`` then, on success, the old folder (if
    any) is moved aside, ``tmp`` takes its name, and the old one is deleted. On an exception,
    also one raised while committing (a signal landing in the fsyncs), ``tmp`` is removed and
    the old folder is untouched.
    """

    def __init__(self, final: Path) -> None:
        self.final = final
        self.tmp = final.parent / f".{final.name}.tmp-{os.getpid()}"
        self.old = final.parent / f".{final.name}.old-{os.getpid()}"

    def __enter__(self) -> Path:
        self.final.parent.mkdir(parents=True, exist_ok=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir()
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        try:
            for f in self.tmp.rglob("*"):
                if f.is_file():
                    _fsync(f)
            if self.final.exists():
                os.replace(self.final, self.old)
            os.replace(self.tmp, self.final)
        except BaseException:  # interrupted while committing (a signal in the fsyncs): as before
            if self.old.exists() and not self.final.exists():
                os.replace(self.old, self.final)
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        shutil.rmtree(self.old, ignore_errors=True)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def recover(out_dir: Path) -> None:
    """Undo what an interrupted commit left: restore a moved-aside folder, drop temporaries."""
    if not out_dir.is_dir():
        return
    for entry in sorted(out_dir.iterdir()):
        name = entry.name
        if name.startswith(".") and ".old-" in name:
            final = out_dir / name[1:].split(".old-")[0]
            if not final.exists():
                os.replace(entry, final)
            else:
                shutil.rmtree(entry, ignore_errors=True)
        elif name.startswith(".") and ".tmp-" in name:
            shutil.rmtree(entry, ignore_errors=True)


def finite_or_none(obj: Any) -> Any:
    """JSON has no NaN or infinity: they become null."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not math.isfinite(float(obj)):
        return None
    return obj


def write_npz(arrays: dict[str, np.ndarray], path: Path) -> None:
    """``.npz`` that is the same bytes for the same arrays (``numpy.savez`` stamps the time)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, buf.getvalue())


def read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ArtifactError(f"{path}: unreadable artifact ({exc})") from None
