"""`make fuzz`: every hostile case of tests/test_hostile.py, the long hypothesis runs (400 generated files per
format) and the play server's load at 50, 100 and 200 concurrent clients; the counts and latencies go to
benchmarks/results/fuzz.json (README, "Hostile input").

    .venv/bin/python benchmarks/fuzz.py
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "fuzz.json"


class Record:
    """Each test's outcome, and the load test's measurements (its ``record_property("load", ...)``)."""

    def __init__(self):
        self.outcomes: dict[str, str] = {}
        self.load: list[dict] = []

    def pytest_runtest_logreport(self, report):
        if report.when == "call" or (report.when == "setup" and report.outcome != "passed"):
            self.outcomes[report.nodeid] = report.outcome
            for name, value in report.user_properties:
                if name == "load":
                    self.load.append(value)


def main() -> int:
    record = Record()
    started = time.perf_counter()
    code = pytest.main(["-q", "-p", "no:cacheprovider", "-m", "fuzz or not fuzz", "-o", "addopts=",
                        str(ROOT / "tests" / "test_hostile.py")], plugins=[record])
    outcomes = list(record.outcomes.values())
    result = {
        "command": "make fuzz (benchmarks/fuzz.py)",
        "machine": f"{platform.machine()}, {platform.python_version()}",
        "seconds": round(time.perf_counter() - started, 1),
        "cases": len(outcomes),
        "passed": outcomes.count("passed"),
        "failed": outcomes.count("failed"),
        "skipped": outcomes.count("skipped"),
        "failures": sorted(k for k, v in record.outcomes.items() if v == "failed"),
        "play_server_load": sorted(record.load, key=lambda r: r["clients"]),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"{result['cases']} cases: {result['passed']} passed, {result['failed']} failed; "
          f"play server: " + ", ".join(f"{r['clients']} clients p50 {r['p50_s'] * 1000:.0f} ms p99 "
                                        f"{r['p99_s'] * 1000:.0f} ms {r['errors']} errors"
                                        for r in result["play_server_load"]) + f" -> {OUT}")
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
