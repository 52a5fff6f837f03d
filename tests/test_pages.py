"""The one splicer of generated sections (``sb3_magail.common.pages``), in both marker syntaxes."""

from __future__ import annotations

from sb3_magail.common.pages import keep_marked_sections, markers, replace_section, section, splice


def test_splice_replaces_a_section_in_place_and_appends_a_new_one():
    text = "# Page\n\nprose before\n\n<!-- table: begin -->\nold\n<!-- table: end -->\n\nprose after\n"
    spliced = splice(text, "table", "new\nrows")
    assert spliced == "# Page\n\nprose before\n\n<!-- table: begin -->\nnew\nrows\n<!-- table: end -->\n\nprose after\n"
    assert section(spliced, "table") == "new\nrows"
    appended = splice(spliced, "other", "more")
    assert appended.endswith("prose after\n\n<!-- other: begin -->\nmore\n<!-- other: end -->\n")
    assert splice("", "table", "x") == "<!-- table: begin -->\nx\n<!-- table: end -->\n"
    assert markers("table") == ("<!-- table: begin -->", "<!-- table: end -->")


def test_the_old_marker_syntaxes_are_read_and_rewritten_in_the_current_one(tmp_path):
    old = "a\n<!-- mack-protocol:begin (kept) -->\nstale\n<!-- mack-protocol:end -->\nb\n"
    assert (
        splice(old, "mack-protocol", "fresh")
        == "a\n<!-- mack-protocol: begin -->\nfresh\n<!-- mack-protocol: end -->\nb\n"
    )
    page = tmp_path / "reproduction.md"
    page.write_text("intro\n<!-- reproduce: runs/quick -->\nold report\n<!-- end reproduce: runs/quick -->\noutro\n")
    replace_section(page, "reproduce runs/quick", "## new report")
    text = page.read_text()
    assert "old report" not in text and text.count("## new report") == 1 and text.startswith("intro\n")
    assert text.endswith("<!-- reproduce runs/quick: end -->\noutro\n")
    replace_section(page, "reproduce runs/quick", "## newer")
    assert "## new report" not in page.read_text() and page.read_text().count("reproduce runs/quick: begin") == 1


def test_keep_marked_sections_keeps_other_writers_sections_once(tmp_path):
    page = tmp_path / "experts.md"
    assert keep_marked_sections(page, "generated\n") == "generated\n"  # no page yet
    page.write_text("old generated\n<!-- by-hand: begin -->\nkept\n<!-- by-hand: end -->\nloose text\n")
    kept = keep_marked_sections(page, "generated\n")
    assert kept == "generated\n\n<!-- by-hand: begin -->\nkept\n<!-- by-hand: end -->\n"
    assert (
        keep_marked_sections(page, "generated\n<!-- by-hand: begin -->\nnew\n<!-- by-hand: end -->\n").count("kept")
        == 0
    )
