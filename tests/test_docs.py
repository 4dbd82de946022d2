"""The docs stay true to the code: the reference is printed from the definitions, the README is short
and names every preset, every module the code and the docs name imports, and nothing cites a file
outside the repository or an issue number."""

import importlib
import importlib.util
import re
import subprocess
from pathlib import Path

from rcforce_gym import reference
from rcforce_gym.presets import PRESETS

ROOT = Path(__file__).resolve().parents[1]


def _tracked(*patterns: str, untracked: bool = False) -> list[Path]:
    """The repository's files matching ``patterns``; with ``untracked``, the new ones git does not ignore too."""
    more = ["--others", "--exclude-standard"] if untracked else []
    out = subprocess.run(["git", "ls-files", "--cached", *more, *patterns], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout  # fmt: skip
    return [ROOT / p for p in out.split()]


def test_the_reference_page_is_the_one_the_definitions_print():
    """docs/reference.md is `python -m rcforce_gym.reference`: regenerate it after changing an argument."""
    assert (ROOT / "docs" / "reference.md").read_text() == reference.markdown()


def test_the_readme_is_short_and_names_every_preset_and_both_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    for env_id in PRESETS:
        assert f"`{env_id}`" in text, env_id
    commands = re.findall(r"^python3 -m venv .*$", text, flags=re.MULTILINE)
    assert len(commands) == 2 and commands[1].endswith("python -m pytest")
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -e ".[test]"' in ci and "python -m pytest" in ci and "ruff check" in ci


#: a Markdown link or image, ``[text](target)`` or ``![alt](target)``: its target
_LINK = re.compile(r"\]\(([^)\s]+)\)")


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, the punctuation but hyphens dropped, each space a hyphen."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def unresolved_links(page: Path, text: str | None = None) -> list[str]:
    """The relative links of the Markdown ``page`` (its ``text``, where given) whose file is missing, or whose
    ``#anchor`` names no heading of the file it points to; a web address is not followed."""
    text = page.read_text() if text is None else text
    out = []
    for target in _LINK.findall(text):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        file = page if not path else page.parent / path
        if not file.exists():
            out.append(f"{page.name} links to {target}: there is no {path}")
        elif anchor and file.suffix == ".md":
            headings = {_anchor(h) for h in re.findall(r"^#+ (.+)$", file.read_text(), flags=re.MULTILINE)}
            if anchor not in headings:
                out.append(f"{page.name} links to {target}: {path or page.name} has no heading #{anchor}")
    return out


#: a duration a page quotes ("44 s", "38.7–42.8 s", "about 3 min"; not "5 ms", not "2.62 rad/s")
_DURATION = re.compile(r"(?<![\w.])(\d[\d,]*(?:\.\d+)?(?:–\d[\d,]*(?:\.\d+)?)? (?:s|min))\b")
#: the README's durations that are settings, not measurements: rcforce-train's time budget
_SETTINGS = {"600 s"}


def speed_table() -> list[dict[str, str]]:
    """docs/speed.md's table "What a user waits for", one dict per row (its header's names)."""
    text = (ROOT / "docs" / "speed.md").read_text()
    section = text.split("## What a user waits for", 1)[1].split("\n## ", 1)[0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    return [dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")), strict=True)) for line in lines[2:]]


def test_every_time_the_readme_quotes_is_a_row_of_the_measured_speed_table():
    """The README quotes a time only where docs/speed.md's table has it (one measurement, with when and on which
    tree), and links to that table."""
    rows = speed_table()
    assert rows and all(row["measured"] and row["wall"] for row in rows)
    walls = {duration for row in rows for duration in _DURATION.findall(row["wall"])}
    text = (ROOT / "README.md").read_text()
    quoted = set(_DURATION.findall(text)) - _SETTINGS
    assert quoted and quoted <= walls, f"quoted in README.md, not in docs/speed.md's table: {sorted(quoted - walls)}"
    assert "docs/speed.md#what-a-user-waits-for" in text
    assert any("README's code block" in row["what"] for row in rows)


def test_the_readme_headline_table_is_the_one_the_run_wrote():
    """The README's headline table is summary.md's table at a glance (docs/results.md is a --full run's summary.md),
    verbatim: regenerate results.md, then copy that section; its configurations are named as in the full tables."""
    results = (ROOT / "docs" / "results.md").read_text()
    glance = results[results.index("At a glance:") : results.index("The whole table:")].strip()
    assert glance in (ROOT / "README.md").read_text()
    full = next(line for line in results.splitlines() if line.startswith("| scenario |"))
    names = {cell.strip() for cell in full.split("|")[2:-1]}
    rows = [line for line in glance.splitlines() if line.startswith("| `")]
    shown = [name for row in rows for name in re.findall(r"`(\w+)`", row.split("|")[1])]
    assert sorted(shown) == sorted(names)  # each configuration once, a base law beside the one it equals


def test_every_link_of_the_docs_resolves_inside_the_repository():
    """README.md, docs/*.md and every other Markdown file of the repository: each relative link's file exists, and
    its #anchor is a heading of that file."""
    pages = [p for p in _tracked("*.md", untracked=True) if p.exists()]
    assert ROOT / "README.md" in pages and ROOT / "docs" / "results.md" in pages
    problems = [problem for page in pages for problem in unresolved_links(page)]
    assert not problems, "\n".join(problems)


def test_a_link_checker_that_finds_what_is_broken(tmp_path):
    """The checker itself: a missing file, a missing heading and a good link of each kind."""
    (tmp_path / "other.md").write_text("# The first step\n\ntext\n")
    page = tmp_path / "page.md"
    page.write_text("## Here\n[a](other.md) [b](other.md#the-first-step) [c](#here) ![d](other.md) "
                    "[e](https://example.org/x) [f](gone.md) [g](other.md#nowhere) [h](#nor-here)\n")  # fmt: skip
    assert [p.split(": ")[1] for p in unresolved_links(page)] == [
        "there is no gone.md", "other.md has no heading #nowhere", "page.md has no heading #nor-here"]  # fmt: skip


def test_every_link_of_a_runs_written_outputs_resolves_in_its_folder(tmp_path):
    """A small run of the evaluation (two baselines, the smoke run's scenarios, no figures): every relative link of
    the Markdown it writes (summary.md) resolves from the run's folder, wherever that folder is."""
    from rcforce_gym.evaluation import cli

    out = tmp_path / "anywhere" / "run"
    assert cli.main(["--quick", "--policies", "position_only", "reaction_compensation", "--out", str(out),
                     "--no-plots"]) == 0  # fmt: skip
    written = sorted(out.glob("*.md"))
    assert [p.name for p in written] == ["summary.md"]
    for page in written:
        assert not unresolved_links(page), unresolved_links(page)
        assert "docs/benchmark.md" in page.read_text()  # named, for a reader with the repository


def test_no_file_cites_design_notes_outside_the_repository_or_an_issue_number():
    files = [p for p in _tracked("*.py", "*.md", "*.xml", "*.yml", "*.toml") if p.exists()]
    for path in files:
        text = path.read_text()
        for match in re.finditer(r"(\S*)design\.md", text):
            assert match[1].endswith("docs/") or path.parent.name == "docs", f"{path}: {match[0]}"
        assert not re.search(r"\b[Ii]ssues? ?#?\d+", text), f"{path} names an issue number"


_NAME = r"[A-Za-z_]\w*"
#: a dotted name in a Sphinx role (:mod:, :func:, :class:, :data:, :meth:, :attr:) or in backticks, in the
#: package's namespace or in one of the old top-level ones
_REFERENCE = re.compile(
    rf"(?::(?:mod|func|class|data|meth|attr):`~?|``|(?<!`)`)((?:rcforce_gym|agents|evaluation|training)(?:\.{_NAME})+)"
    r"(?=[`(\[])"
)
_RUN_MODULE = re.compile(rf"\bpython3? -m ({_NAME}(?:\.{_NAME})*)")
#: the old top-level packages: now rcforce_gym.agents, rcforce_gym.evaluation and rcforce_gym.training
_OLD_NAMESPACES = ("agents", "evaluation", "training")
#: the endings of a file name such as ``evaluation.json``, which is no module
_FILE_ENDINGS = {"json", "md", "csv", "yml", "yaml", "png", "py", "toml", "txt", "zip", "safetensors", "onnx", "xml"}


def _resolve(name: str) -> str | None:
    """Why the dotted ``name`` does not resolve (None where it does): its longest importable module prefix,
    then each further part an attribute."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        module_name = ".".join(parts[:i])
        try:
            obj = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name is not None and not module_name.startswith(err.name):  # a module it imports is missing
                return f"importing {module_name} fails: {err}"
            continue
        except Exception as err:  # noqa: BLE001  (a module that fails to import is the finding)
            return f"importing {module_name} fails: {type(err).__name__}: {err}"
        for k, attr in enumerate(parts[i:], start=i):
            if not hasattr(obj, attr):
                return f"{'.'.join(parts[:k])} has no attribute {attr!r}"
            obj = getattr(obj, attr)
        return None
    return f"no module {parts[0]}"


def _runnable(module: str) -> str | None:
    """Why ``module`` cannot run as a script with -m (None where it can): found, not imported (importing
    a command's module would run it); an old top-level namespace is no module either, though the
    checkout's agents/ folder would import from the working directory."""
    if module.split(".")[0] in _OLD_NAMESPACES:
        return "the old top-level namespace (it runs only from a checkout's root; name it under rcforce_gym.)"
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError) as err:
        return f"its package does not import: {err}"
    if spec is None:
        return "no such module"
    if spec.submodule_search_locations is not None and importlib.util.find_spec(f"{module}.__main__") is None:
        return "a package without __main__"
    return None


def test_every_module_the_code_and_the_docs_name_imports():
    """Every dotted reference in backticks or a Sphinx role that begins rcforce_gym. names a module (and an
    attribute past it) that imports; none names the old top-level agents, evaluation or training; every
    ``python -m`` command names a module that runs."""
    unresolved = []
    for path in _tracked("*.py", "*.md", "*.yml", "*.toml", untracked=True):
        if not path.exists():
            continue
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            where = f"{path.relative_to(ROOT)}:{number}"
            for match in _REFERENCE.finditer(line):
                name = match[1]
                if name.rsplit(".", 1)[-1] in _FILE_ENDINGS:
                    continue
                if name.split(".")[0] in _OLD_NAMESPACES:
                    unresolved.append(f"{where}: {name}: the old top-level namespace (name it under rcforce_gym.)")
                elif problem := _resolve(name):
                    unresolved.append(f"{where}: {name}: {problem}")
            for match in _RUN_MODULE.finditer(line):
                if problem := _runnable(match[1]):
                    unresolved.append(f"{where}: python -m {match[1]}: {problem}")
    assert not unresolved, f"{len(unresolved)} references do not resolve:\n" + "\n".join(unresolved)
