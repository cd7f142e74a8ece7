"""The docs as a reader meets them: a short benchmarks summary whose figures all come from generated blocks,
one page per bench subject, seed differences in one place, links that resolve, no talk about the process."""

from __future__ import annotations

import re
from pathlib import Path

from bumptool.names import BENCH_SUBJECTS

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
PAGES = sorted(DOCS.rglob("*.md")) + [REPO / "README.md"]


def _blocks(text: str) -> str:
    """``text`` without its generated blocks."""
    return re.sub(r"<!-- bench:(\w+) -->.*?<!-- /bench:\1 -->", "", text, flags=re.S)


def test_benchmarks_summary_is_short_and_has_no_hand_table():
    """docs/benchmarks.md: under 200 lines, one generated block and one plot per subject, and no table outside
    the generated blocks (the tables live in docs/bench/<subject>.md)."""
    text = (DOCS / "benchmarks.md").read_text()
    assert len(text.splitlines()) < 200
    assert text.index("## In brief") < min(text.index(f"<!-- bench:{s} -->") for s in BENCH_SUBJECTS)
    for subject in BENCH_SUBJECTS:
        block = re.search(rf"<!-- bench:{subject} -->(.*?)<!-- /bench:{subject} -->", text, re.S).group(1)
        assert block.count("![") == 1 and f"](bench/{subject}.md)" in block, subject
    hand = _blocks(text)
    assert not [line for line in hand.splitlines() if line.startswith("|")]
    assert "![" not in hand


def test_every_subject_page_holds_its_generated_tables():
    """docs/bench/<subject>.md exists for each subject, links back, and carries the subject's generated block
    whose figures exist beside it."""
    for subject in BENCH_SUBJECTS:
        page = (DOCS / "bench" / f"{subject}.md").read_text()
        assert "](../benchmarks.md)" in page, subject
        block = re.search(rf"<!-- bench:{subject} -->(.*?)<!-- /bench:{subject} -->", page, re.S).group(1)
        assert "|---" in block, subject
        for fig in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", block):
            assert (DOCS / "bench" / fig).is_file(), (subject, fig)


def test_relative_links_resolve():
    """Every relative link of the docs and the README points at a file that exists."""
    broken = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(REPO)} -> {target}")
    assert not broken, broken


def test_seed_differences_live_in_one_page():
    """Only docs/seed-notes.md lists where bumptool differs from the seed; other pages link to it."""
    heading = re.compile(r"^#+ .*differ.*seed|^#+ .*seed.*differ", re.I | re.M)
    places = [p.name for p in PAGES if p.name != "seed-notes.md" and heading.search(_blocks(p.read_text()))
              and "seed-notes.md" not in p.read_text()]
    assert not places, places
    assert heading.search((DOCS / "seed-notes.md").read_text())


def test_no_process_talk():
    """The docs talk about the program, not about how it was made."""
    words = re.compile(r"\bthe issue\b|\bissue's\b|\bengineers?'?s?\b|\bhelpers?\b|\bowned by\b", re.I)
    found = [f"{p.relative_to(REPO)}: {m.group(0)}" for p in PAGES for m in words.finditer(p.read_text())]
    assert not found, found
