"""The report stage: both languages, links, numbers from the tables, PDF, user templates."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from solver.cli import main
from solver.errors import ConfigError
from solver.pipeline import Runner
from solver.scenario import load_scenario
from solver.stages.report import BUNDLED_TEMPLATES, export_templates, tex_available
from tests.conftest import DATA, SHARED, copied_run

FAST = SHARED
needs_tex = pytest.mark.skipif(not tex_available(), reason="latexmk and xelatex are not installed")
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


@pytest.fixture(scope="module", params=["en", "zh"])
def sanity_report(request, tmp_path_factory, sanity_shared):
    """The shared sanity run, copied (these tests write into it) in each language; the Chinese
    figures as PNG only (embedding the CJK font in each PDF figure takes most of their time;
    tests/stages/figures checks a Chinese PDF figure)."""
    out = tmp_path_factory.mktemp(f"report_{request.param}") / "run"
    lang = [f"report.lang={request.param}"] + (["figures.formats=png"] if request.param == "zh" else [])
    out, run = copied_run(sanity_shared, out, lang)
    return request.param, out, run


def _cells(folder: Path) -> set[str]:
    """Every number that occurs in a result table's CSV."""
    found: set[str] = set()
    for csv in folder.glob("*.csv"):
        frame = pd.read_csv(csv, dtype=str, keep_default_na=False)
        for cell in frame.to_numpy().ravel():
            found |= set(re.findall(r"\d+(?:\.\d+)?", cell.replace(",", "")))
    return found


def test_both_formats_are_written_without_leftover_template_syntax(sanity_report):
    lang, out, run = sanity_report
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    tex = (out / "report" / "report.tex").read_text(encoding="utf-8")
    for text in (md, tex):
        assert "{{" not in text and "{%" not in text and "((#" not in text
        assert "??" not in text
    heading = "摘要" if lang == "zh" else "Abstract"
    assert f"## {heading}" in md
    assert "\\begin{abstract}" in tex
    if lang == "zh":
        assert "ctexart" in tex
    assert run.results["tables"].lang == lang and run.results["figures"].lang in (lang, "en")


def test_every_image_the_markdown_links_exists(sanity_report):
    _, out, _ = sanity_report
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) >= 10
    for link in links:
        assert not link.startswith("/") and (out / "report" / link).is_file(), link
    tex = (out / "report" / "report.tex").read_text(encoding="utf-8")
    for path in re.findall(r"\\includegraphics(?:\[[^\]]*\])?\{([^}]+)\}", tex):
        assert list((out / "report").glob(path + ".*")), path  # graphicx picks the PDF


def test_the_report_states_the_margins_validation(sanity_report):
    # the claim is the validation runs' exact bound, said with their count (SHARED: 1 run)
    lang, out, run = sanity_report
    v = run.results["safety"].validation
    assert v is not None and v.runs == 1
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    said = "draws of their own, none of which sized a buffer" if lang == "en" else "这些抽样均未参与缓冲的确定"
    paragraph = next(p for p in md.split("\n\n") if said in p)
    assert f"{100 * v.upper:.1f}" in paragraph and re.search(r"\b1 (more time |次)", paragraph)
    # one run cannot show the 5 % target, and the paragraph says so
    assert not v.claims(run.results["safety"].target)
    assert ("do not show the target" if lang == "en" else "不足以证明达到目标") in paragraph


def test_the_numbers_in_the_abstract_are_the_tables(sanity_report):
    lang, out, _ = sanity_report
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    heading = "摘要" if lang == "zh" else "Abstract"
    abstract = md.split(f"## {heading}", 1)[1].split("**", 1)[0]
    numbers = re.findall(r"(?<![A-Za-z_])\d+(?:\.\d+)?", abstract.replace("×", " "))
    assert len(numbers) >= 10
    cells = _cells(out / "tables")
    assert not [n for n in numbers if n not in cells]


@needs_tex
def test_the_word_copy_has_the_papers_headings_tables_images_and_equations(sanity_report):
    import zipfile

    import docx

    lang, out, _ = sanity_report
    md = (out / "report" / "report.md").read_text(encoding="utf-8")
    path = out / "report" / "report.docx"
    doc = docx.Document(str(path))
    heads = [p.text for p in doc.paragraphs if p.style.name.startswith("Heading")]
    md_heads = [line.lstrip("#").strip().replace("`", "").replace("\\", "") for line in md.splitlines()
                if re.match(r"^#{1,6} ", line)]
    assert heads == md_heads
    separators = [line for line in md.splitlines() if re.match(r"^\|(:?-+:?\|)+$", line)]
    assert len(doc.tables) == len(separators) >= 10
    assert len(doc.inline_shapes) == md.count("![") >= 10
    with zipfile.ZipFile(path) as z:
        body = z.read("word/document.xml").decode("utf-8")
        styles = z.read("word/styles.xml").decode("utf-8")
    assert len(re.findall(r"<m:oMathPara>", body)) == md.count("$$") // 2 > 0  # display equations as Word's
    default = re.search(r"<w:rPrDefault>.*?</w:rPrDefault>", styles, flags=re.S).group(0)
    if lang == "zh":
        assert 'w:eastAsia="SimSun"' in default and 'w:val="zh-CN"' in default
    else:
        assert 'w:val="en-US"' in default


def test_a_failed_word_conversion_is_a_line_not_a_failed_run(sanity_shared, tmp_path, monkeypatch):
    import shutil as sh

    from solver.errors import ReportError
    from solver.stages.report import artifacts as report_artifacts

    def broken(folder, lang, name="report"):
        raise ReportError("report.docx not built: pandoc crashed")

    monkeypatch.setattr(report_artifacts, "build_docx", broken)
    sc, shared, _ = sanity_shared
    out = tmp_path / "run"
    sh.copytree(shared, out)
    run = Runner(sc, out, overrides=SHARED + ["report.pdf=off"], log=None).run(only="report")
    assert run.ran == ["report"]
    assert not (out / "report" / "report.docx").exists()
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "report.docx" not in page and (out / "report" / "report.md").is_file()


def test_the_pdf_is_built_and_has_no_dangling_reference(sanity_report):
    _, out, _ = sanity_report
    pdf = out / "report" / "report.pdf"
    assert pdf.is_file() and pdf.read_bytes().startswith(b"%PDF")
    assert pdf.stat().st_size > 100_000  # the figures are in it
    assert not (out / "report" / "report.log").exists()  # left only when the build failed


def test_a_users_templates_are_used_and_a_broken_one_is_named(tmp_path, sanity_report):
    lang, out, _ = sanity_report
    if lang != "en":
        pytest.skip("one language is enough")
    mine = tmp_path / "mine"
    written = export_templates(mine)
    assert {p.relative_to(mine).as_posix() for p in written} >= {
        "en/report.md.j2", "en/report.tex.j2", "en/body.j2", "zh/report.md.j2", "zh/body.j2",
        "partials/md.j2", "partials/tex.j2",
    }
    with pytest.raises(ConfigError, match="not empty"):
        export_templates(mine)
    body = mine / "en" / "body.j2"
    body.write_text(body.read_text().replace('"Problem restatement"', '"What we were asked"'))
    sc = load_scenario(DATA / "sanity.yaml")
    overrides = FAST + [f"report.templates={mine}", "report.pdf=off"]
    report = Runner(sc, out, overrides=overrides, log=None).run()
    assert report.ran == ["report"]  # nothing upstream re-runs for a template change
    assert "## What we were asked" in (out / "report" / "report.md").read_text()
    body.write_text(body.read_text() + "\n{{ facts.no_such_number }}\n")
    with pytest.raises(ConfigError, match=r"report template en/report.md.j2: .*no_such_number"):
        Runner(sc, out, overrides=overrides, log=None).run()
    body.write_text("{% if %}\n")
    with pytest.raises(ConfigError, match=r"en/body.j2, line 1"):
        Runner(sc, out, overrides=overrides, log=None).run()
    assert "What we were asked" in (out / "report" / "report.md").read_text()  # the last good one stays


def test_template_export_command(tmp_path, capsys):
    assert main(["templates", "export", str(tmp_path / "t")]) == 0
    assert (tmp_path / "t" / "en" / "report.tex.j2").read_bytes() == (BUNDLED_TEMPLATES / "en" / "report.tex.j2").read_bytes()
    assert main(["templates", "export", str(tmp_path / "t")]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["run", str(DATA / "sanity.yaml"), "--templates", str(tmp_path / "nope")]) == 2


def test_a_sweep_beside_the_run_becomes_a_section_of_the_report(sanity_report):
    lang, out, _ = sanity_report
    if lang != "en":
        pytest.skip("one language is enough")
    from solver import sweep as sw
    from solver.stages.report.sweep_files import write_sweep

    sc = load_scenario(DATA / "sanity.yaml")
    params = [sw.parse_param("safety.separation=5,10"), sw.parse_param("schedule.strategy=milp,prioritized")]
    rows = sw.execute(sw.plan_sweep(sc, params, out / "sweep", overrides=["safety.margin=0"]), "local", workers=1)
    write_sweep(sw.results_frame(params, rows), [p.path for p in params], out / "sweep", "schedule", "en",
                sc.digest())
    report = Runner(sc, out, overrides=FAST + ["report.pdf=off"], log=None).run()
    assert report.ran == ["report"]
    md = (out / "report" / "report.md").read_text()
    section = md.split("### Parameter sweep", 1)[1]
    assert "ran 4 variants" in section and "| safety.separation | schedule.strategy |" in section
    assert (out / "report" / "figures" / "sweep_heatmap.png").is_file()
    # switched off, the section goes
    Runner(sc, out, overrides=FAST + ["report.pdf=off", "report.sweep=off"], log=None).run()
    assert "Parameter sweep" not in (out / "report" / "report.md").read_text()


# --- the review page (outputs/<name>/index.html) --------------------------------------------------


def _refs(page: str) -> list[str]:
    return sorted(set(re.findall(r'(?:src|href)="([^"#]+)"', page)))


def test_the_page_shows_the_run_and_links_only_inside_its_folder(sanity_report):
    lang, out, run = sanity_report
    page = (out / "index.html").read_text(encoding="utf-8")
    refs = _refs(page)
    assert not [r for r in refs if re.match(r"[a-z]+:", r)], "a link or a script leaves the folder"
    missing = [r for r in refs if not (out / r).is_file()]
    assert not missing, missing
    figures = run.results["figures"]
    for name in figures.names:  # every figure, with its caption
        assert f'src="figures/{name}.png"' in page
    for t in run.results["tables"].tables:
        assert f'id="table-{t.name}"' in page
    for card in re.findall(r'class="card" href="#(table-[a-z_]+)"', page):
        assert f'id="{card}"' in page
    assert 'src="animations/flight.mp4"' in page and 'src="report/plotly.min.js"' in page
    assert "report/report.md" in page and ("report/report.pdf" in page or "not built" in page or "未生成" in page)
    assert ('lang="zh"' in page) == (lang == "zh")
    assert "Plotly.newPlot" in page and '"frames":' in page


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian: apt-get install chromium)")
def test_headless_chromium_draws_the_page_offline(sanity_report, tmp_path):
    lang, out, _ = sanity_report
    if lang != "en":
        pytest.skip("one language is enough for the browser")
    base = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--host-resolver-rules=MAP * ~NOTFOUND", "--virtual-time-budget=20000",
            "--allow-file-access-from-files"]
    url = (out / "index.html").as_uri()
    shot = tmp_path / "review.png"  # one launch gives the page's DOM and its picture
    dom = subprocess.run([*base, "--dump-dom", f"--screenshot={shot}", "--window-size=1280,2000", url],
                         capture_output=True, text=True, timeout=180).stdout
    assert 'data-drawn="yes"' in dom, "the 3D view was not drawn"
    assert 'data-media="ok"' in dom, "an image or the video did not load"
    assert shot.is_file() and shot.stat().st_size > 20_000
    keep = Path(__file__).resolve().parents[3] / "outputs" / "test-screenshots"
    keep.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(shot, keep / "review_sanity.png")
