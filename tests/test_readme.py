"""The README's reuse snippets run as written."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Use agrl's parts in your own TorchRL project"


def _snippets() -> list[str]:
    text = README.read_text()
    assert SECTION in text, f"the README lost its section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_the_section_has_its_snippets():
    assert len(_snippets()) == 3


@pytest.mark.parametrize("index", [0, 1, 2])
def test_readme_snippet_runs(index):
    exec(
        compile(_snippets()[index], f"README.md snippet {index}", "exec"),
        {"__name__": f"readme_snippet_{index}"},
    )
