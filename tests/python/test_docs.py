"""The documentation points only inside the repository: no absolute path of a development
machine, no note outside the clone (issue: docs citing shared notes by absolute path), and every
relative Markdown link resolves to a file of the repository."""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOCS = sorted([REPO / "README.md", REPO / "models" / "README.md", *(REPO / "docs").glob("*.md")])
# Paths a reader of a clone does not have: this workplace's layout and home directories (a
# scratch path such as /tmp in a command is fine: every machine has one).
OUTSIDE = re.compile(r"(/work/|/root/|/home/|\.\./shared/|shared/docs/|shared/seed/)")
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")


def test_docs_name_no_path_outside_the_repository():
    bad = []
    for doc in DOCS:
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            if OUTSIDE.search(line):
                bad.append(f"{doc.relative_to(REPO)}:{n}: {line.strip()}")
    assert not bad, "docs cite paths outside the repository:\n" + "\n".join(bad)


def test_relative_links_resolve():
    bad = []
    for doc in DOCS:
        for target, _ in LINK.findall(doc.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (doc.parent / target).exists():
                bad.append(f"{doc.relative_to(REPO)}: {target}")
    assert not bad, "links to missing files:\n" + "\n".join(bad)


def test_the_lint_catches_an_absolute_path():
    assert OUTSIDE.search("the spec is `/work/shared/docs/method.md`")
    assert not OUTSIDE.search("the spec is [method-notes.md](method-notes.md)")
