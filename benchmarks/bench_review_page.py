"""How fast a run's review page (``<run>/index.html``) loads in headless Chromium, and its size.

    .venv/bin/python benchmarks/bench_review_page.py outputs/city [--repeat 5]

A copy of the page, beside the original (so its relative links hold), gets a script that writes
the browser's own load time (``performance.getEntriesByType("navigation")[0].loadEventEnd``:
from the request to the end of the ``load`` event, every image and the video's metadata
included; plotly's script is fetched after it, and the 3D view drawn then) and whether the 3D
view was drawn by then; Chromium
(headless, no network: every host name fails) opens it ``--repeat`` times, in real time, and
the figures are printed: each load, the median, and the page's size with what it loads (its
``src`` files, plotly's script included). The copy is removed afterwards.
"""

from __future__ import annotations

import argparse
import re
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

PROBE = """<script>
window.addEventListener("load", () => setTimeout(() => {
  const nav = performance.getEntriesByType("navigation")[0];
  document.body.setAttribute("data-load-ms", nav.loadEventEnd.toFixed(0));
  const view = document.querySelector("[data-drawn]");
  document.body.setAttribute("data-drawn-state", view ? view.getAttribute("data-drawn") : "none");
}, 0));
</script>"""


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    sys.exit("Chromium is not installed (apt-get install chromium)")


def size_kb(run: Path, page: str) -> int:
    refs = set(re.findall(r'src="([^"#:]+)"', page))  # what it loads, not the paper it links
    files = [run / "index.html", *(run / r for r in refs)]
    return sum(f.stat().st_size for f in files if f.is_file()) // 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder with index.html")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--page", default="index.html", help="the page in the run folder (a variant to compare)")
    args = ap.parse_args()
    page = (args.run / args.page).read_text(encoding="utf-8")
    probe = args.run / "_load_probe.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
    cmd = [chromium(), "--headless=new", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--dump-dom", probe.resolve().as_uri()]
    times = []
    try:
        for k in range(args.repeat):
            dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
            found = re.search(r'data-load-ms="(\d+)"', dom)
            drawn = re.search(r'data-drawn-state="([^"]*)"', dom)
            ms = int(found.group(1)) if found else None
            state = "drawn" if drawn and drawn.group(1) == "yes" else "not yet"
            print(f"load {k + 1}: {ms} ms, 3D view at the load event: {state}")
            if ms is not None:
                times.append(ms)
    finally:
        probe.unlink(missing_ok=True)
    if times:
        print(f"median {statistics.median(times):.0f} ms over {len(times)} loads; "
              f"page with what it loads {size_kb(args.run, page)} kB")


if __name__ == "__main__":
    main()
