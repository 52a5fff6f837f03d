"""The README stays short and its results are the generated pages' numbers; docs/reproduction.md links the
generated reports instead of holding copies of them."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
REPORTS = sorted((ROOT / "docs" / "reproduction").glob("*/report.md"))
#: a measured number as the reports write it: a sign or not, and at least two decimals (-0.072, +0.357, 0.912)
NUMBER = re.compile(r"(?<![\w.])[+-]?\d+\.\d{2,}(?![\w.])")


def _section(text: str, title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


def test_readme_is_short_and_has_the_two_commands():
    text = README.read_text()
    assert len(text.splitlines()) <= 120
    assert "make demo" in text and "make test" in text
    assert "docs/reproduction.md" in _section(text, "Results")


def test_every_number_of_the_readme_results_is_on_a_generated_page():
    expected = {
        "competitive",
        "competitive-long",
        "cost",
        "full",
        "multiwalker",
        "multiwalker-bumpy",
        "quick",
        "thinned",
    }
    assert {p.parent.name for p in REPORTS} == expected, REPORTS
    generated = "\n".join(path.read_text() for path in REPORTS)
    numbers = NUMBER.findall(_section(README.read_text(), "Results"))
    assert len(numbers) >= 5  # the paragraph quotes measured results
    missing = [n for n in numbers if n not in generated]
    assert not missing, f"README numbers found on no generated report (docs/reproduction/*/report.md): {missing}"


#: any measured-looking decimal of the prose (a version after "Python" is not one)
MEASURED = re.compile(r"(?<![\w.])(?<!Python )[+-]?\d+\.\d+(?![\w.])")
#: a paragraph that carries the command its numbers come from
COMMAND = re.compile(r"`(sb3-magail |python -m benchmarks\.|python benchmarks/|make )[^`]*`")
GUIDES = [README, ROOT / "docs" / "your-own-game.md", *sorted((ROOT / "docs" / "api" / "guide").glob("*.rst"))]


def test_every_number_of_the_readme_and_the_guides_is_generated_or_carries_its_command():
    """Outside code, a paragraph's numbers are all on a generated report, or the paragraph names its command."""
    generated = "\n".join(path.read_text() for path in REPORTS)
    for page in GUIDES:
        text = re.sub(r"^```.*?^```|^\.\. code-block::.*?(?=^\S)", "", page.read_text(), flags=re.M | re.S)
        for paragraph in re.split(r"\n\s*\n", text):
            prose = re.sub(r"``[^`]*``|`[^`]*`", "", paragraph)
            numbers = [n for n in MEASURED.findall(prose) if n not in generated]
            assert not numbers or COMMAND.search(paragraph), (
                f"{page.relative_to(ROOT)}: {numbers} are on no generated report and the paragraph names no "
                f"command: {paragraph[:200]!r}"
            )


def test_the_number_pattern_reads_the_reports_way_of_writing_them():
    assert NUMBER.findall("MAGAIL - BC -0.072 [-0.104, -0.040], 0.912 +- 0.026, 5 seeds, 2e5 steps") == [
        "-0.072",
        "-0.104",
        "-0.040",
        "0.912",
        "0.026",
    ]


def test_reproduction_page_links_the_generated_reports_instead_of_copying_them():
    page = (ROOT / "docs" / "reproduction.md").read_text()
    for report in REPORTS:
        assert f"({report.relative_to(ROOT / 'docs').as_posix()})" in page, report
    assert "<!-- reproduce:" not in page and "## Reproduction of the paper:" not in page
