"""The README and docs/ stay true: every Python example runs as written and prints the
output shown after it, every relative link resolves, every design choice the code cites
exists, and the package's imports follow the layers docs/architecture.md documents."""

from __future__ import annotations

import ast
import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.glob("*.md"))]

FENCE = re.compile(r"^```([\w+-]*)[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?")


def examples(page: Path) -> list[tuple[str, str, int]]:
    """(code, expected output, line) of each ```python block of a page; the ```text block
    right after it (nothing but blank lines between) is the output it prints."""
    text = page.read_text(encoding="utf-8")
    blocks = list(FENCE.finditer(text))
    found = []
    for i, block in enumerate(blocks):
        if block.group(1) != "python":
            continue
        line = text.count("\n", 0, block.start(2)) + 1
        after = blocks[i + 1] if i + 1 < len(blocks) else None
        assert after is not None and after.group(1) == "text" and not text[block.end():after.start()].strip(), \
            f"{page.name}:{line}: a python block must be followed by a ```text block with what it prints"
        found.append((block.group(2), after.group(2), line))
    return found


def masked(output: str) -> list[str]:
    """The lines of an output, numbers masked in the lines that report a wall-clock timing (' ms')."""
    return [NUMBER.sub("#", line) if " ms" in line else line for line in output.splitlines()]


def run(code: str, page: Path, line: int, namespace: dict) -> str:
    """Execute one example (tracebacks point at its lines of the page) and return its stdout."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        exec(compile("\n" * (line - 1) + code, str(page), "exec"), namespace)
    return buffer.getvalue()


def test_readme_examples_run_in_order_and_print_what_the_readme_shows():
    blocks = examples(README)
    assert len(blocks) >= 2
    namespace: dict = {}
    for code, expected, line in blocks:
        assert masked(run(code, README, line, namespace)) == masked(expected), f"README.md:{line}"
    plan = namespace["plan"]
    assert (plan.level, plan.mode, plan.status) == (2, "emergency", "ok")  # as the README says


@pytest.mark.parametrize("index", range(len(examples(README))))
def test_each_readme_example_runs_on_its_own_as_a_script(index):
    code, expected, line = examples(README)[index]
    assert masked(run(code, README, line, {"__name__": "__main__"})) == masked(expected), f"README.md:{line}"


@pytest.mark.parametrize("page", [p for p in PAGES[1:] if examples(p)], ids=lambda p: p.name)
def test_docs_examples_print_what_the_page_shows(page):
    namespace: dict = {"__name__": "__main__"}
    for code, expected, line in examples(page):
        assert masked(run(code, page, line, namespace)) == masked(expected), f"{page.name}:{line}"


@pytest.mark.parametrize("page, index", [(p, i) for p in PAGES[1:] for i in range(1, len(examples(p)))],
                         ids=lambda value: value.name if isinstance(value, Path) else str(value))
def test_each_later_docs_example_runs_on_its_own(page, index):
    # A reader copies one block, not the page: each block after a page's first (which the
    # test above runs from an empty namespace) must run alone and print what it shows.
    code, expected, line = examples(page)[index]
    assert masked(run(code, page, line, {"__name__": "__main__"})) == masked(expected), f"{page.name}:{line}"


# --- links -------------------------------------------------------------------------------

LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def prose(text: str) -> str:
    """The text without fenced blocks and inline code (links there are not links)."""
    return re.sub(r"`[^`\n]*`", "", FENCE.sub("", text))


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"\s", "-", re.sub(r"[^\w\- ]", "", text))


def anchors(page: Path) -> set[str]:
    return {anchor(h) for h in HEADING.findall(FENCE.sub("", page.read_text(encoding="utf-8")))}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_to_an_existing_file(page):
    broken = []
    for target in LINK.findall(prose(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
            continue
        path, _, fragment = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            broken.append(f"{target} (no such file)")
        elif fragment and resolved.suffix == ".md" and fragment not in anchors(resolved):
            broken.append(f"{target} (no heading #{fragment})")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def test_the_docs_index_lists_every_page():
    index = prose((DOCS / "README.md").read_text(encoding="utf-8"))
    linked = {Path(t.partition("#")[0]).name for t in LINK.findall(index)}
    missing = [p.name for p in DOCS.glob("*.md") if p.name != "README.md" and p.name not in linked]
    assert not missing, f"docs/README.md does not link {missing}"


# --- design choices ------------------------------------------------------------------------

CHOICES = DOCS / "design-choices.md"
CITATION = re.compile(r"\bchoices?\s+(\d+)(?:\s*(?:[–-]|and)\s*(\d+))?", re.I)


def numbered_choices() -> list[int]:
    return [int(n) for n in re.findall(r"^(\d+)\. \*\*", CHOICES.read_text(encoding="utf-8"), re.M)]


def test_design_choices_are_numbered_once_in_order():
    numbers = numbered_choices()
    assert numbers == list(range(1, len(numbers) + 1))


def test_every_choice_the_code_tests_and_docs_cite_exists():
    known = set(numbered_choices())
    sources = [*ROOT.glob("react_mpc/**/*.py"), *ROOT.glob("tests/**/*.py"), *ROOT.glob("models/*.toml"),
               *ROOT.glob("scenarios/**/*.md"), *ROOT.glob("scenarios/*.toml"), *PAGES, ROOT / "CHANGELOG.md"]
    dangling = []
    for source in sources:
        if not source.is_file():
            continue
        for match in CITATION.finditer(source.read_text(encoding="utf-8", errors="replace")):
            low = int(match.group(1))
            high = int(match.group(2) or low)
            if not all(n in known for n in range(low, max(low, high) + 1)):
                dangling.append(f"{source.relative_to(ROOT)}: {match.group(0)!r}")
    assert not dangling, dangling


# --- architecture -----------------------------------------------------------------------------

def documented_layers() -> dict[str, int]:
    """Module → layer from the table of docs/architecture.md ("| 3 | `risk`, `vehicle` | ...")."""
    section = (DOCS / "architecture.md").read_text(encoding="utf-8").split("## How the packages depend", 1)[1]
    section = section.split("\n## ", 1)[0]
    layers = {}
    for number, modules in re.findall(r"^\|\s*(\d+)\s*\|([^|]*)\|", section, re.M):
        for name in re.findall(r"`([\w.]+)`", modules):
            layers[name] = int(number)
    return layers


def _unit(parts: list[str], modules: set[str]) -> str:
    """The top-level module or package of ``react_mpc`` a dotted path belongs to; the
    package itself (its ``__init__``, ``__version__``) is ``react_mpc``."""
    return parts[1] if len(parts) > 1 and parts[1] in modules else "react_mpc"


def test_imports_point_one_way_as_the_architecture_page_documents():
    layers = documented_layers()
    package = ROOT / "react_mpc"
    modules = {p.stem for p in package.glob("*.py") if p.stem != "__init__"} | \
              {p.parent.name for p in package.glob("*/__init__.py")}
    unplaced = sorted((modules | {"react_mpc"}) - set(layers))
    assert not unplaced, f"docs/architecture.md has no layer for {unplaced}"
    wrong = []
    for path in package.rglob("*.py"):
        parts = ["react_mpc", *path.relative_to(package).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        here = parts if path.name == "__init__.py" else parts[:-1]  # the package relative imports start from
        importer = _unit(parts, modules)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here[:len(here) - node.level + 1] + (node.module.split(".") if node.module else [])
                targets = [base] if node.module else [base + [alias.name] for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "react_mpc":
                targets = [node.module.split(".")]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".") for a in node.names if a.name.split(".")[0] == "react_mpc"]
            else:
                continue
            for target in targets:
                imported = _unit(target, modules)
                if imported != importer and layers[imported] >= layers[importer]:
                    wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} ({importer}, layer {layers[importer]}) "
                                 f"imports {'.'.join(target)} ({imported}, layer {layers[imported]})")
    assert not wrong, wrong
