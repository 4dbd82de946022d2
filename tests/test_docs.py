"""The docs stay true to the code: the reference is printed from the definitions, the README is short
and names every preset, and nothing cites a file outside the repository or an issue number."""

import re
import subprocess
from pathlib import Path

from rcforce_gym import reference
from rcforce_gym.presets import PRESETS

ROOT = Path(__file__).resolve().parents[1]


def _tracked(*patterns: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, check=True, capture_output=True, text=True).stdout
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


def test_every_link_of_the_docs_points_inside_the_repository():
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text()):
            if not target.startswith("http"):
                assert (page.parent / target).exists(), f"{page.name} links to {target}, which is not in the repository"


def test_no_file_cites_design_notes_outside_the_repository_or_an_issue_number():
    files = [p for p in _tracked("*.py", "*.md", "*.xml", "*.yml", "*.toml") if p.exists()]
    for path in files:
        text = path.read_text()
        for match in re.finditer(r"(\S*)design\.md", text):
            assert match[1].endswith("docs/") or path.parent.name == "docs", f"{path}: {match[0]}"
        assert not re.search(r"\b[Ii]ssues? ?#?\d+", text), f"{path} names an issue number"
