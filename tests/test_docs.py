"""The repository explains itself, and its examples are true."""

from __future__ import annotations

import re
import subprocess
import tomllib
from pathlib import Path

import numpy as np

from analysis.cli import build_parser
from scenarios import load_scenario

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
# Files the developers' notes live in, outside the repository (spelled so this file does
# not name them itself).
OUTSIDE = ("NOTES" + ".md", ".." + "/shared")


def test_no_reference_to_files_outside_the_repository():
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    outside = []
    for name in files:
        path = ROOT / name
        if path.suffix not in (".py", ".md", ".toml", ".txt", ".cfg") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        if any(needle in text for needle in OUTSIDE):
            outside.append(name)
    assert not outside


def test_readme_scenario_example_is_the_shipped_one():
    block = next(b for b in re.findall(r"```toml\n(.*?)```", README, re.S) if "paper" in b)
    data = tomllib.loads(block.replace('description = "..."', 'description = ""'))
    scn = load_scenario(data["name"])
    assert data["d_safe"] == scn.d_safe and data["n_splines"] == scn.n_splines
    np.testing.assert_array_equal(data["start"], scn.start)
    np.testing.assert_array_equal(data["goal"], scn.goal)
    np.testing.assert_array_equal(data["obstacles"][0]["center"], scn.centers[0])


def test_readme_commands_name_real_subcommands_and_options():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for command, rest in re.findall(r"^swarmpath (\w[\w-]*)(.*)$", README, re.M):
        assert command in sub.choices, command
        parser = sub.choices[command]
        nested = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
        word = rest.split()[0] if rest.split() else ""
        if nested and word in nested[0].choices:
            parser = nested[0].choices[word]
        options = {o for a in parser._actions for o in a.option_strings}
        for opt in re.findall(r"(--[a-z][a-z-]*)", rest):
            assert opt in options, f"swarmpath {command} {opt}"


def test_readme_example_solver_is_the_shipped_example():
    shipped = (ROOT / "examples" / "my_solver.py").read_text()
    code = re.search(r"```python\n(from dataclasses.*?)```", README, re.S).group(1)
    body = shipped[shipped.index("from dataclasses") :].replace("  # fmt: skip", "")
    assert code.strip() == body.strip()
