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


MODEL = (ROOT / "docs" / "model.md").read_text()


def _section(text: str, number: int) -> str:
    start = text.index(f"\n## {number}. ")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _stated(text: str) -> dict[str, str]:
    """Every ``name = value`` stated in backticks in ``text``."""
    return dict(re.findall(r"`(\w+) = ([^`]+)`", text))


def _same(stated: str, default: object) -> bool:
    value = stated.strip().strip('"')
    if isinstance(default, bool):
        return value == str(default)
    if isinstance(default, tuple):
        return tuple(float(v) for v in re.findall(r"[-\d.e]+", value)) == default
    if isinstance(default, int | float):
        return float(value) == float(default)
    return value == str(default)


def test_model_swarm_defaults_are_the_code_defaults():
    from dataclasses import fields

    from planners import VPSO

    stated = _stated(_section(MODEL, 1))
    stated["c1"] = stated["c2"] = "2"  # written "c1 = c2 = 2"
    for f in fields(VPSO):
        if f.name in stated:
            assert _same(stated[f.name], f.default), (f.name, stated[f.name], f.default)
    for name in ("particles", "iterations", "w", "vmax", "boundary"):
        assert name in stated, name
    assert 'boundary = "reflect"' in _section(MODEL, 1)
    row = next(line for line in _section(MODEL, 7).splitlines() if "boundary handling" in line)
    assert row.split("|")[2].strip().startswith("`reflect`")


def test_model_ipopt_settings_are_the_code_defaults():
    from dataclasses import fields

    from planners.paths import IpoptSettings

    row = next(line for line in _section(MODEL, 7).splitlines() if "| IPOPT polish |" in line)
    stated = _stated(row)
    for f in fields(IpoptSettings):
        assert f.name in stated, f.name  # every setting named
        assert _same(stated[f.name], f.default), (f.name, stated[f.name], f.default)


def test_model_tracking_defaults_are_the_code_defaults():
    from dataclasses import fields

    from planners.tracking import TrackingParams

    text = _section(MODEL, 5)
    stated = _stated(text[text.index("**Defaults**") :])
    named = [f for f in fields(TrackingParams) if f.name in stated]
    assert {f.name for f in named} >= {"mass", "b", "k_p", "k_d", "a", "b_r", "c"}
    for f in named:
        assert _same(stated[f.name], f.default), (f.name, stated[f.name], f.default)
    assert f"disc of radius {TrackingParams().spawn_radius:g}" in text
    assert f"until {TrackingParams().settle_time:g} s after" in text


def test_model_describes_the_shipped_studies():
    from analysis.harness import list_studies, load_study

    text = _section(MODEL, 6)
    for name in list_studies():
        assert f"`{name}`" in text, name
    described = re.findall(r"`([\w-]+)` \([^)]*?master seed (\d+), (\d+) runs", text)
    assert {n for n, _, _ in described} >= {"paper-tuning", "paper-functions", "paper-paths"}
    for name, seed, runs in described:
        cfg = load_study(name)
        assert (int(seed), int(runs)) == (cfg.seed, cfg.runs), name


def test_model_polish_starts_from_route_classes():
    text = MODEL[MODEL.index("**The IPOPT polish**") :]
    assert "`routes = k`" in text and "select_starts" in text
    assert "starts from several route classes, not only from the swarm's best" in " ".join(
        text.split()
    )


def test_readme_names_every_shipped_study():
    from analysis.harness import list_studies

    flat = " ".join(README.split())
    listed = re.search(r"Shipped studies \(.*?\): ((?:`[\w-]+`(?:, )?)+)\.", flat).group(1)
    assert re.findall(r"`([\w-]+)`", listed) == list_studies()


PAPER_TITLE = "Path Planing and Tracking For Multi-Robot System Based On Improved PSO"


def test_the_paper_is_cited_in_the_model_and_the_readme():
    for text in (MODEL, README):
        flat = " ".join(text.split())
        assert PAPER_TITLE in flat
        assert "Northeast Dianli University" in flat


def test_readme_solver_parameter_table_is_the_code_defaults():
    from dataclasses import fields

    from planners import VPSO

    table = README[README.index("### Solver parameters (PSO and VPSO)") :]
    rows = {}
    for line in table.splitlines()[4:]:
        if not line.startswith("| `"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        for name in re.findall(r"`(\w+)`", cells[0]):
            rows[name] = cells[1]
    rows["c1"], rows["c2"] = (v.strip() for v in rows["c1"].split(","))
    for f in fields(VPSO):
        assert f.name in rows, f.name
        stated = rows[f.name].strip("`")
        if f.default is None:
            assert stated == "None", f.name
        else:
            assert _same(stated, f.default), (f.name, stated, f.default)
