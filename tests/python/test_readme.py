"""Every Python snippet in analysis/README.md runs against the synthetic dataset."""

import re

import pytest

from conftest import ANALYSIS

SNIPPETS = re.findall(r"```python\n(.*?)```", (ANALYSIS / "README.md").read_text(), re.S)


def test_readme_has_snippets():
    assert len(SNIPPETS) == 4


@pytest.mark.parametrize("snippet", SNIPPETS, ids=lambda s: s.split()[1])
def test_snippet_runs(snippet, synthetic_dataset, capsys):
    assert 'DIR = "out"\n' in snippet
    exec(snippet.replace('DIR = "out"', f'DIR = "{synthetic_dataset.path}"'), {})
    assert capsys.readouterr().out.strip()
