"""docs/RESULTS.md's table of the paper's shot is the one make demo measures: demo.py checks
it after every run and rewrites it with --update-docs."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "scripts"))

REPORT = """# CamDodge evaluation: paper_cube

512 fragments.

| method | hits | effort_dv | bake_seconds |
|---|---|---|---|
| none | 11 | 0 | 13.9 |
| camdodge | 0 | 42 | 15.7 |

Unsteered, 11 fragment(s) ...
"""


def test_the_demo_checks_and_updates_the_results_table(tmp_path):
    import demo

    doc = tmp_path / "RESULTS.md"
    doc.write_text(
        f"# Results\n\nBefore.\n\n{demo.TABLE_START}\n| method | hits | effort_dv |\n"
        f"|---|---|---|\n| none | 11 | 0 |\n| camdodge | 0 | 149 |\n{demo.TABLE_END}\n\nAfter.\n"
    )
    assert demo.check_results(REPORT, doc) == "differs"
    assert demo.check_results(REPORT, doc, update=True) == "updated"
    text = doc.read_text()
    assert "| camdodge | 0 | 42 |" in text and "149" not in text
    assert "seconds" not in text and "15.7" not in text  # timings are no result
    assert text.startswith("# Results\n\nBefore.") and text.endswith("\n\nAfter.\n")
    assert demo.check_results(REPORT, doc) == "same"


def test_the_shipped_results_doc_has_the_demo_table_block():
    import demo

    text = demo.RESULTS.read_text()
    assert text.count(demo.TABLE_START) == 1 and text.count(demo.TABLE_END) == 1
    block = text.split(demo.TABLE_START)[1].split(demo.TABLE_END)[0].strip().splitlines()
    assert block[0].startswith("| method |") and any(r.startswith("| camdodge |") for r in block)
