"""The speed regression guard (slow): the throughput ratios of benchmarks/env_speed.py, each against a
reference run in the same process, stay within 20 % of those recorded for this kind of machine."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def test_no_speed_ratio_fell_more_than_20_percent_below_its_record(tmp_path):
    res = subprocess.run(
        [sys.executable, "benchmarks/env_speed.py", "--seconds", "1", "--out", str(tmp_path), "--check"],
        cwd=ROOT, check=False, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    measured = json.loads((tmp_path / "speed.json").read_text())
    recorded = json.loads((ROOT / "benchmarks" / "speed_reference.json").read_text())
    assert measured["machine"] in recorded, f"no ratios recorded for {measured['machine']}: run env_speed.py --record"
