"""The README's Python quick start runs as written (in a scratch folder
beside the repository's specs), and prints what its comments say."""

import contextlib
import io
import os
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def quick_start():
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_quick_start_runs(tmp_path, monkeypatch):
    os.symlink(ROOT / "specs", tmp_path / "specs")
    monkeypatch.chdir(tmp_path)
    code = quick_start()
    out = io.StringIO()
    scope = {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), scope)
    lines = out.getvalue().splitlines()
    assert lines == ["continuous-infeasible 2", "True"]
    assert (tmp_path / "bypass.cert.json").is_file()
    env = scope["env"]
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
