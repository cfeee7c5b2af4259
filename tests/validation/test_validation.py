"""hsim.validation: its statistics, one tiny real check, and the JSON and exit code of
``hsim validate``."""
import json
import math
import re
import types

import numpy as np
import pytest

from hsim import cli, validation
from hsim.validation import stats, suite


def test_blocking_keeps_the_standard_error_of_independent_samples():
    x = np.random.default_rng(1).normal(size=4096)
    est = stats.blocked_standard_error(x)
    assert est["naive_se"] == pytest.approx(1 / 64, rel=0.05)
    assert est["se"] == pytest.approx(1 / 64, rel=0.25)
    assert est["se"] >= est["naive_se"] and est["blocks"] >= 16 and est["converged"]


def test_blocking_finds_the_standard_error_of_a_correlated_series():
    """AR(1) series with a = 0.9: the true standard error is √((1 + a)/(1 − a)) σ_x/√n, 4.4
    times the naive one (Flyvbjerg & Petersen 1989). The plateau, read conservatively (the
    largest of its noisy levels), is high by 5–10 % on average, and never far below."""
    rng = np.random.default_rng(2)
    a, n, series = 0.9, 2 ** 15, 8
    noise = rng.normal(size=(n, series))
    x = np.empty((n, series))
    x[0] = noise[0] / math.sqrt(1 - a * a)
    for i in range(1, n):
        x[i] = a * x[i - 1] + noise[i]
    true = math.sqrt((1 + a) / (1 - a)) / math.sqrt(1 - a * a) / math.sqrt(n)
    found = [stats.blocked_standard_error(x[:, j]) for j in range(series)]
    ratios = np.array([f["se"] for f in found]) / true
    assert all(f["naive_se"] < true / 3 for f in found)
    assert 0.95 < np.mean(ratios) < 1.25
    assert ratios.min() > 0.85
    assert all(f["block"] >= 16 for f in found)


def test_ratio_standard_error_of_a_rate():
    rng = np.random.default_rng(3)
    counts = np.full(2000, 50.0)
    times = rng.gamma(50.0, 1 / 50.0, size=2000)  # 50 events of rate 50 per sample
    est = stats.ratio_standard_error(counts, times)
    assert est["value"] == pytest.approx(50.0, rel=0.01)
    assert est["se"] == pytest.approx(50.0 / math.sqrt(50 * 2000), rel=0.25)


def test_kolmogorov_smirnov_against_the_normal_law():
    rng = np.random.default_rng(4)
    d, p = stats.ks_normal(rng.normal(size=20_000))
    assert d < stats.ks_critical(20_000) and p > 0.001
    d, p = stats.ks_normal(rng.uniform(-2, 2, size=20_000))
    assert d > stats.ks_critical(20_000) and p < 1e-6


def test_a_lattice_has_a_bragg_peak_and_a_gas_has_none():
    grid = np.stack(np.meshgrid(np.arange(10), np.arange(10), indexing="ij"), -1).reshape(-1, 2)
    assert stats.bragg_peak(grid + 0.5, [10.0, 10.0], kmin=5.0, kmax=7.0) == pytest.approx(1.0)
    gas = np.random.default_rng(5).uniform(0, 10, size=(100, 2))
    assert stats.bragg_peak(gas, [10.0, 10.0]) < 0.2


def test_one_tiny_equilibrium_point(tmp_path):
    """A real check end to end: 200 disks at φ = 0.3, the JSON and the report with its figure."""
    tiny = {"eq_n": 200, "eq_points": {2: (0.3,)}, "eq_min": 20, "eq_melt": 20,
            "eq_samples": 200, "eq_snapshots": 4}
    rec = validation.run(["equilibrium"], quick=True, settings=tiny,
                         json_path=tmp_path / "v.json", report_path=tmp_path / "r.md",
                         quiet=True)
    names = [c.name for c in rec.checks]
    assert len(names) == 5 and not rec.failed, [c.row() for c in rec.failed]
    identity = next(c for c in rec.checks if "identity" in c.name)
    assert identity.expected == pytest.approx(1 + 0.375 / 200, rel=1e-4)  # microcanonical
    rows = json.loads((tmp_path / "v.json").read_text())["checks"]
    assert [r["name"] for r in rows] == names
    report = (tmp_path / "r.md").read_text()
    assert "(equilibrium.png)" in report and (tmp_path / "equilibrium.png").stat().st_size > 0


def _fake_section(passed):
    def run(rec, cfg):
        rec.start("Fake")
        rec.within("fake check", 1.0 if passed else 2.0, 1.0, 0.5, 0.0)
        return {"figure": None, "notes": ["a note"]}
    return types.SimpleNamespace(TITLE="Fake", run=run)


@pytest.mark.parametrize("passed, code", [(True, 0), (False, 1)])
def test_hsim_validate_writes_the_checks_and_exits_non_zero_on_a_failure(
        tmp_path, monkeypatch, capsys, passed, code):
    monkeypatch.setitem(suite.SECTIONS, "cooling", _fake_section(passed))
    out, report = tmp_path / "sub" / "validation.json", tmp_path / "report.md"
    assert cli.main(["validate", "--quick", "--only", "cooling", "--json", str(out),
                     "--report", str(report)]) == code
    data = json.loads(out.read_text())
    assert set(data) == {"checks", "command", "machine", "wall_s"}
    assert data["checks"] == [{"name": "fake check", "measured": 1.0 if passed else 2.0,
                               "expected": 1.0, "tolerance": 0.5, "passed": passed,
                               "wall_s": 0.0, "section": "Fake"}]
    assert data["command"].startswith("hsim validate --quick --json")
    text = out.read_text() + report.read_text()
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b|\b[0-9a-f]{7,40}\b", text)  # no dates, hashes
    assert "a note" in report.read_text()
    printed = capsys.readouterr().out
    assert ("FAILED: fake check" in printed) == (not passed)


def test_unknown_sections_are_refused():
    with pytest.raises(ValueError, match="unknown validation sections"):
        validation.run(["nonsense"])
