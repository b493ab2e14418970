"""``report.docx``: the paper for Word, converted from ``report.md`` by pandoc.

pandoc comes with ``pypandoc-binary``. It turns the Markdown's headings, pipe tables and images
(``figures/*.png``, found through ``--resource-path``) into Word's, and its ``$...$`` and
``$$...$$`` TeX into Word equations (OMML). The styles are pandoc's default reference document
with the document's language set and, for a Chinese paper, the East Asian font named
:data:`CJK_FONT` (the font Chinese contest papers are set in; Word substitutes its own where it
is missing). The zip's dates are fixed (``SOURCE_DATE_EPOCH``), so the same Markdown gives the
same bytes.
"""

from __future__ import annotations

import os
import re
import subprocess
import zipfile
from pathlib import Path

from ...errors import ReportError

CJK_FONT = "SimSun"
"""East Asian font of a Chinese ``report.docx`` (宋体)."""
LANGS = {"en": "en-US", "zh": "zh-CN"}


def pandoc_path() -> str:
    """The pandoc that ``pypandoc-binary`` ships (or one on the PATH)."""
    import pypandoc

    return pypandoc.get_pandoc_path()


def reference_doc(path: Path, lang: str) -> Path:
    """pandoc's default reference document, its default run language (and for Chinese its
    East Asian font) set in ``word/styles.xml``; written to ``path``."""
    data = subprocess.run([pandoc_path(), "--print-default-data-file", "reference.docx"],
                          capture_output=True, check=True).stdout
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(data)
    with zipfile.ZipFile(tmp) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            body = src.read(item.filename)
            if item.filename == "word/styles.xml":
                body = _styled(body.decode("utf-8"), lang).encode("utf-8")
            item.date_time = (1980, 1, 1, 0, 0, 0)
            dst.writestr(item, body)
    tmp.unlink()
    return path


def _styled(styles: str, lang: str) -> str:
    """``styles.xml`` with the default run properties' language and, for Chinese, their East
    Asian font :data:`CJK_FONT` in place of the theme's."""
    tag = LANGS.get(lang, "en-US")
    match = re.search(r"<w:rPrDefault>\s*<w:rPr>(.*?)</w:rPr>", styles, flags=re.S)
    if match is None:
        raise ReportError("pandoc's reference.docx has no default run properties to set the language in")
    inner = re.sub(r"<w:lang [^>]*/>", f'<w:lang w:val="{tag}" w:eastAsia="zh-CN"/>', match.group(1))
    if lang == "zh":
        inner = re.sub(r'w:eastAsiaTheme="[^"]*"', f'w:eastAsia="{CJK_FONT}"', inner)
    start, end = match.span(1)
    return styles[:start] + inner + styles[end:]


def build_docx(folder: Path, lang: str, name: str = "report") -> Path:
    """Convert ``folder/<name>.md`` into ``folder/<name>.docx`` (see the module docstring).

    Raises
    ------
    ReportError
        When pandoc fails (its message).
    """
    ref = reference_doc(folder / "_reference.docx", lang)
    out = folder / f"{name}.docx"
    cmd = [
        pandoc_path(), f"{name}.md", "--from", "markdown", "--to", "docx", "--output", out.name,
        "--resource-path", ".", "--reference-doc", ref.name, "--metadata", f"lang={LANGS.get(lang, 'en-US')}",
    ]
    env = dict(os.environ, SOURCE_DATE_EPOCH="0")
    try:
        proc = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=300)
    finally:
        ref.unlink(missing_ok=True)
    if proc.returncode != 0 or not out.is_file():
        raise ReportError(f"{name}.docx not built: {(proc.stderr or proc.stdout).strip().splitlines()[-1:]}")
    return out
