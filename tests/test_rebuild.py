"""`python -m analysis.rebuild`: every committed study's figures and tables from its README's own
commands, and a check that the committed tables are what its trials give."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from analysis import rebuild

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "analysis" / "results"


def test_every_study_folder_has_its_commands_and_their_inputs():
  """Each results folder with trials (data/) has a README whose commands rebuild it; every
  input they name is committed, except the runs/ folders of the studies that committed only
  their summaries (and say so)."""
  cmds = rebuild.commands()
  studies = {c.study for c in cmds}
  with_data = {p.parent.name for p in RESULTS.glob("*/data")}
  assert with_data <= studies, sorted(with_data - studies)
  for c in cmds:
    assert c.out.startswith(f"analysis/results/{c.study}"), c.text()  # a study writes its own
    for path in rebuild.missing_inputs(c):
      assert path.startswith("runs/") and c.study not in with_data, c.text()
  table1 = [c for c in cmds if c.study == "table1" and c.module == "analysis"]
  assert len(table1) == 1 and "analysis/results/table1/dt_data/*" in table1[0].args
  expanded = rebuild._expand(table1[0].args, ROOT)
  dt = sorted(str(p.relative_to(ROOT)) for p in (RESULTS / "table1" / "dt_data").iterdir())
  assert [a for a in expanded if "/dt_data/" in a] == dt and len(dt) > 1


def test_commands_read_continued_lines_and_flags(tmp_path):
  study = tmp_path / "analysis" / "results" / "s"
  study.mkdir(parents=True)
  (study / "README.md").write_text(
    "text\n\n```bash\nmjx-swarm sweep sweeps/x.toml --out DIR\n"
    "mjx-swarm figures analysis/results/s/data other/data \\\n"
    "  --where robot_friction=0.6 --notes n.md --out analysis/results/s/f  # a comment\n"
    "python -m analysis.engines --ref a b --other c --out analysis/results/s/e\n```\n"
    "```python\nmjx-swarm figures not/bash --out x\n```\n",
    encoding="utf-8",
  )
  figures, engines = rebuild.commands(tmp_path)
  assert figures.module == "analysis" and figures.out == "analysis/results/s/f"
  assert figures.inputs() == ["analysis/results/s/data", "other/data", "n.md"]
  assert engines.module == "analysis.engines" and engines.inputs() == ["a", "b", "c"]
  assert rebuild.main(["nope", "--root", str(tmp_path)]) == 2


def _copy(study: str, tmp: Path) -> Path:
  dst = tmp / "analysis" / "results" / study
  shutil.copytree(RESULTS / study, dst)
  return dst


def test_check_passes_on_the_committed_tables_and_names_each_drift(tmp_path, capsys):
  """The CG-against-Newton comparison rebuilds as committed; a changed value and a lost column
  each fail the check, by file, and a committed table no command writes is listed."""
  d = _copy("robots_cg", tmp_path)
  assert rebuild.main(["robots_cg", "--check", "--root", str(tmp_path)]) == 0
  table = d / "engines" / "cg_vs_newton" / "engine_comparison.csv"
  committed = pd.read_csv(table)
  changed = committed.copy()
  changed.loc[0, "rel_change"] *= 1 + 1e-6
  changed.to_csv(table, index=False)
  committed.to_csv(table.with_name("other.csv"), index=False)
  assert rebuild.main(["robots_cg", "--check", "--root", str(tmp_path)]) == 1
  out, err = capsys.readouterr()
  assert "engine_comparison.csv: values differ in rel_change" in err
  assert "cg_vs_newton: not rebuilt here: other.csv" in out  # listed, not failed
  committed.drop(columns="moved").to_csv(table, index=False)
  assert rebuild.main(["robots_cg", "--check", "--root", str(tmp_path)]) == 1
  assert "engine_comparison.csv: columns" in capsys.readouterr().err


def test_rebuild_in_place_writes_what_is_committed(tmp_path):
  """Without --check the study's own folder is rewritten, to the same tables."""
  d = _copy("robots_cg", tmp_path)
  table = d / "engines" / "cg_vs_newton" / "engine_comparison.csv"
  table.unlink()
  assert rebuild.main(["robots_cg", "--root", str(tmp_path)]) == 0
  pd.testing.assert_frame_equal(
    pd.read_csv(table),
    pd.read_csv(RESULTS / "robots_cg" / "engines" / "cg_vs_newton" / "engine_comparison.csv"),
  )


@pytest.mark.slow
def test_check_passes_on_a_figures_study():
  """A whole figures study (its report's every CSV table) rebuilds from its trials as
  committed."""
  assert rebuild.main(["table1_chen_half_stiff", "--check"]) == 0


def test_readme_row_counts_the_commands():
  """The README's command table row says how many commands and folders the rebuild runs."""
  cmds = rebuild.commands()
  ran = [c for c in cmds if not rebuild.missing_inputs(c)]
  row = next(
    line
    for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    if line.startswith("| `python -m analysis.rebuild")
  )
  studies = {c.study for c in cmds}
  assert f"({len(ran)} commands of {len(studies)} study folders" in row
  assert f"the {len(cmds) - len(ran)} whose trials are not committed are listed as skipped" in row


def test_check_notes_list_what_differs_without_failing(tmp_path):
  committed, rebuilt = tmp_path / "c", tmp_path / "r"
  (rebuilt / "sub").mkdir(parents=True)
  committed.mkdir()
  (committed / "a.csv").write_text("x\n1\n")
  (committed / "report.md").write_text("old")
  for f in ("b.csv", "sub/c.csv"):
    (rebuilt / f).write_text("x\n1\n")
  (rebuilt / "report.md").write_text("new")
  assert rebuild.check_notes(committed, rebuilt) == [
    ": not rebuilt here: a.csv",
    ": not committed: b.csv, sub/c.csv",
    "/report.md: its text differs",
  ]
  (rebuilt / "report.md").write_text("old")
  (committed / "b.csv").write_text("x\n1\n")
  (committed / "sub").mkdir()
  (committed / "sub" / "c.csv").write_text("x\n1\n")
  (rebuilt / "a.csv").write_text("x\n1\n")
  assert rebuild.check_notes(committed, rebuilt) == []
  assert rebuild.compare_tables(committed, rebuilt) == []
