"""harness/cosim.py: scenario validation (exit 2, field named, nothing written) and a short run."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COSIM = ROOT / "harness" / "cosim.py"


def run_cli(tmp_path, scenario) -> subprocess.CompletedProcess:
    path = tmp_path / "scenario.json"
    path.write_text(scenario if isinstance(scenario, str) else json.dumps(scenario))
    return subprocess.run([sys.executable, str(COSIM), str(path), "--results",
                           str(tmp_path / "results"), "--no-progress"],
                          capture_output=True, text=True, timeout=600)


BASE = {"name": "short_sine", "occupant": "M50", "material": "thesis",
        "excitation": {"type": "sine", "amplitude_m_s2": 1.0, "frequency_hz": 5.0},
        "duration_s": 2.0, "step_s": 0.001}


@pytest.mark.parametrize("bad, field", [
    ({**BASE, "duraton_s": 3}, "duraton_s"),                                  # unknown key
    ({**BASE, "step_s": -0.001}, "step_s"),                                   # negative step
    ({**BASE, "excitation": {"type": "sine", "amplitude_m_s2": 1.0}}, "frequency_hz"),
    ({**BASE, "material": "steel"}, "material"),
    ("{not json", "line 1"),
])
def test_bad_scenarios_exit_2_and_write_nothing(tmp_path, bad, field):
    r = run_cli(tmp_path, bad)
    assert r.returncode == 2, r.stderr
    assert field in r.stderr
    assert not (tmp_path / "results").exists()


def test_unknown_key_suggests_the_nearest(tmp_path):
    r = run_cli(tmp_path, {**BASE, "duraton_s": 3})
    assert "did you mean duration_s" in r.stderr


def test_short_run_writes_results(tmp_path):
    r = run_cli(tmp_path, BASE)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "short_sine"
    metrics = json.loads((out / "metrics.json").read_text())
    # the thesis body is rigid: the head moves with the 1 m/s^2 floor
    assert metrics["points"]["head"]["peak_m_s2"] == pytest.approx(1.0, rel=0.05)
    for f in ("timeseries.csv", "report.md", "apparent_mass.png", "time_histories.png"):
        assert (out / f).is_file()
