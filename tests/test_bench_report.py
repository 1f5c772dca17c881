"""Saved bench results: their provenance, and the README's figure sections rebuilt from them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from acef.experiments.bench_report import MARKER, markdown

ROOT = Path(__file__).resolve().parents[1]


def acef(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "acef.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def test_the_readmes_bench_sections_rebuild_byte_for_byte_from_the_saved_results(tmp_path):
    """Every bench-NAME section of the README is what `acef bench report` makes of
    docs/bench/NAME.json: no figure in them was typed or edited by hand."""
    readme, results = tmp_path / "README.md", tmp_path / "bench"
    shutil.copy(ROOT / "README.md", readme)
    shutil.copytree(ROOT / "docs" / "bench", results)
    names = MARKER.findall(readme.read_text("utf-8"))
    assert {"tick", "stalls", "view", "link", "real-cue", "feedback", "glove"} <= set(names)
    done = acef("bench", "report", "--results", str(results), "--readme", str(readme))
    assert done.returncode == 0, done.stderr
    assert readme.read_bytes() == (ROOT / "README.md").read_bytes()
    for name in names:
        assert (results / f"{name}.md").read_bytes() == \
            (ROOT / "docs" / "bench" / f"{name}.md").read_bytes()


def test_a_saved_result_without_provenance_is_refused_in_one_line(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- bench-stalls:begin -->\nold\n<!-- bench-stalls:end -->\n")
    saved = json.loads((ROOT / "docs" / "bench" / "stalls.json").read_text("utf-8"))
    del saved["provenance"]
    (tmp_path / "stalls.json").write_text(json.dumps(saved))
    done = acef("bench", "report", "--results", str(tmp_path), "--readme", str(readme))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "stalls.json has no provenance" in done.stderr and "--save" in done.stderr
    assert "old" in readme.read_text()  # nothing was written


def test_save_stamps_commit_versions_machine_and_parameters_and_the_report_uses_it(tmp_path):
    done = acef("bench", "stalls", "--seconds", "0.2", "--save", str(tmp_path))
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "stalls.json").read_text("utf-8"))
    stamp = record["provenance"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                          cwd=ROOT).stdout.strip()
    assert stamp["commit"] == head and isinstance(stamp["dirty"], bool)
    assert {"python", "mujoco", "numpy", "mink"} <= set(stamp["versions"])
    assert stamp["machine"]["cpus"] >= 1 and stamp["machine"]["cpu_model"]
    assert stamp["parameters"] == {"seconds": 0.2, "busy_helpers": False}
    assert stamp["command"][:3] == ["acef", "bench", "stalls"] and stamp["date"][:2] == "20"
    assert record["result"]["seconds"] >= 0.2
    table = (tmp_path / "stalls.md").read_text("utf-8")
    assert table == markdown(record) + "\n"
    assert f"commit {head[:9]}" in table and "seconds=0.2" in table
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- bench-stalls:begin -->\nold\n<!-- bench-stalls:end -->\nb\n")
    assert acef("bench", "report", "--results", str(tmp_path), "--readme",
                str(readme)).returncode == 0
    assert readme.read_text("utf-8") == (f"a\n<!-- bench-stalls:begin -->\n{table}"
                                         "<!-- bench-stalls:end -->\nb\n")


def test_each_bench_takes_only_its_own_options_each_checked_as_it_is_parsed():
    for args, names in [
        (("stalls", "--seconds", "nan"), "--seconds"),
        (("tick", "--seconds", "-1"), "--seconds"),
        (("tick", "--floor-seconds", "0"), "--floor-seconds"),
        (("view", "--rounds", "0"), "--rounds"),
        (("learn", "--target", "1.5"), "--target"),
        (("bus", "--latency-ms", "inf"), "--latency-ms"),
        (("stalls", "--baud", "5"), "--baud"),  # another bench's option
        (("tick", "--rounds", "2"), "--rounds"),
    ]:
        done = acef("bench", *args)
        assert done.returncode == 2, args
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
        assert f"acef bench {args[0]}: error" in done.stderr and names in done.stderr, args
