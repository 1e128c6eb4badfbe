"""The examples in the public docstrings run and print what they say (doctest).

Every twipkit module whose source holds a ``>>>`` example is collected, so a new example is
tested without being listed here. Examples stay short: the whole file runs in seconds.
"""

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules_with_examples() -> list[str]:
    names = []
    for path in sorted((SRC / "twipkit").rglob("*.py")):
        if ">>>" in path.read_text():
            parts = list(path.relative_to(SRC).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            names.append(".".join(parts))
    return names


MODULES = _modules_with_examples()


def test_the_public_api_has_examples():
    # the package, the models and the designs at least (issue 11: doctested examples)
    assert {"twipkit", "twipkit.model.dynamics", "twipkit.control.state_feedback",
            "twipkit.analysis.metrics"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False)
    assert result.attempted > 0, f"{name}: no example was run"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


def test_the_readme_python_example_runs(capsys, monkeypatch):
    # the README's "Python" section uses the package-level API; run it as a user would,
    # from the repository root (it reads examples/muhammad2013_lqr.toml)
    readme = (SRC.parent / "README.md").read_text()
    start = readme.index("## Python")
    block = readme[readme.index("```python\n", start) + len("```python\n"):]
    code = block[:block.index("```\n")]
    assert "import twipkit as tk" in code and "tk.simulate(" in code
    monkeypatch.chdir(SRC.parent)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert "('ok',) (1, 20001, 6)" in printed      # what the README says it prints
