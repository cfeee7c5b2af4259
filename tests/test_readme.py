"""The README shows what its commands print: the summary line of ``make run``'s scene."""
import re
from pathlib import Path

from hsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
TIMINGS = re.compile(r"wall=\S+ cpu=\S+ \(compile \S+\) \S+ coll/s")  # vary from run to run


def test_the_quick_start_summary_line_is_what_hsim_run_prints(tmp_path, capsys, monkeypatch):
    shown = next(line for line in (ROOT / "README.md").read_text().splitlines()
                 if line.startswith("completed: t=20 "))
    monkeypatch.chdir(tmp_path)  # the scene's output goes to out.h5 here
    assert main(["run", str(ROOT / "configs/granular_cooling_2d.yaml"), "--no-progress"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()[-1]
    assert TIMINGS.sub("", printed) == TIMINGS.sub("", shown)
