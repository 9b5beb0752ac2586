"""The documents are up to date with the code, and their links lead somewhere.

* the generated blocks (the parameter tables, the rates table) match what docs/gen_tables.py
  makes from the code, wherever they live;
* the README states the two fresh-machine commands, and CI runs the test command;
* every relative link of README.md, docs/*.md and bench/README.md names an existing file,
  and every ``#anchor`` into a Markdown file names one of its headings (GitHub's slugs).
"""

import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote

import pytest

from conftest import ROOT

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "bench" / "README.md"]

_FENCE = re.compile(r"^\s*(```|~~~)")
_CODE_SPAN = re.compile(r"(`+).*?\1")
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"")


def _prose_lines(text: str):
    """(line number, line) outside fenced code blocks."""
    fence = None
    for n, line in enumerate(text.splitlines(), 1):
        m = _FENCE.match(line)
        if m:
            if fence is None:
                fence = m.group(1)
            elif m.group(1) == fence:
                fence = None
            continue
        if fence is None:
            yield n, line


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text, lower case, punctuation dropped,
    spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text)  # HTML tags
    text = text.lower()
    text = re.sub(r"[^\w\- ]", "", text)  # keeps letters, digits, _, -, space
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose_lines(path.read_text()):
        out.update(_HTML_ANCHOR.findall(line))
        m = _HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        k = seen.get(base, 0)
        seen[base] = k + 1
        out.add(base if k == 0 else f"{base}-{k}")
    return out


def links(path: Path):
    """(line number, target) of every Markdown link and image outside code."""
    for n, line in _prose_lines(path.read_text()):
        for target in _LINK.findall(_CODE_SPAN.sub("", line)):
            yield n, target


def test_slugs_follow_github():
    assert slug("Fast path (numba)") == "fast-path-numba"
    assert slug("Goals: how far, and who may send them") == "goals-how-far-and-who-may-send-them"
    assert slug("Gain tuning: `ssmr_tune`") == "gain-tuning-ssmr_tune"
    assert slug("Real time: which config") == "real-time-which-config"


def test_generated_tables_match_the_code():
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_tables.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_parameter_tables_are_checked(tmp_path):
    """gen_tables.py --check does notice a stale table (on a copy of the documents)."""
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import gen_tables
    finally:
        sys.path.remove(str(ROOT / "docs"))
    texts = {p: p.read_text() for p in gen_tables.documents() if p.exists()}
    holder = next(p for p, t in texts.items() if "<!-- params:ssmr_controller -->" in t)
    stale = dict(texts)
    stale[holder] = stale[holder].replace("| `gamma` | `8` |", "| `gamma` | `9` |")
    assert stale[holder] != texts[holder]
    assert gen_tables.render_all(stale) == texts


def test_readme_states_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert "make demo" in text and "make test" in text
    assert "make test" in (ROOT / ".ci" / "run").read_text()


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc):
    assert doc.exists()
    broken = []
    for n, target in links(doc):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / unquote(file_part)).resolve() if file_part else doc
        where = f"{doc.relative_to(ROOT)}:{n}: {target}"
        if not dest.exists():
            broken.append(f"{where}: no file {dest}")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in anchors(dest):
            broken.append(f"{where}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not broken, "\n".join(broken)
