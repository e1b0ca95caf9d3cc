"""The README's screenshots of the 3D page (`make shots`): `make run`'s snippet.html in headless Chromium at three
times of the snippet, as a user sees it (the whole page, 1200 x 760), into docs/images/viewer-<n>.png.

    .venv/bin/python benchmarks/viewer_shots.py out/serve-food

The three times are the same fractions of the snippet as benchmarks/blender_check.py renders in Blender. The
page's console is read: an error there fails the run (exit 1). Needs Debian's chromium and chromedriver
(`make browser`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMAGES = ROOT / "docs" / "images"
SHOT_FRACTIONS = (0.12, 0.5, 0.85)  # benchmarks/blender_check.py's too


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a `snippet run` folder with snippet.html")
    parser.add_argument("--size", default="1200,760", help="window width,height (default 1200,760)")
    args = parser.parse_args(argv)
    page = Path(args.folder).resolve() / "snippet.html"
    if not page.is_file():
        print(f"error: {page}: no such file (make run writes it)", file=sys.stderr)
        return 2
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or "/usr/bin/chromium"
    profile = tempfile.mkdtemp(prefix="snippet-shots-")
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run",
                 "--disable-background-networking", f"--window-size={args.size}", f"--user-data-dir={profile}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver") or "/usr/bin/chromedriver"),
                              options=options)
    shots = []
    try:
        driver.get(page.as_uri())
        deadline = time.monotonic() + 60
        while not driver.execute_script("return !!(document.body && document.body.dataset.ready)"):
            if time.monotonic() > deadline:
                print("error: the page did not get ready in 60 s", file=sys.stderr)
                return 1
            time.sleep(0.1)
        duration = driver.execute_script("return snippetViewer.duration")
        IMAGES.mkdir(parents=True, exist_ok=True)
        for n, fraction in enumerate(SHOT_FRACTIONS, start=1):
            t = round(fraction * duration, 2)
            driver.execute_script(f"snippetViewer.seek({t})")
            time.sleep(0.2)
            target = IMAGES / f"viewer-{n}.png"
            driver.save_screenshot(str(target))
            shots.append({"file": str(target.relative_to(ROOT)), "time": t,
                          "keyframe": driver.execute_script("return snippetViewer.keyframe()") + 1})
        errors = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
    print(json.dumps({"page": str(page), "duration": duration, "shots": shots, "console_errors": errors}, indent=2))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
