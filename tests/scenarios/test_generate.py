"""The seeded hard-scene generator and the shipped generated scenes (kind ``generated``)."""

from __future__ import annotations

import numpy as np
import pytest

from planners import InputError
from scenarios import GENERATED, generate_hard_scenario, scenario_from_toml, scenario_to_toml
from scenarios._generate import HARD_DISKS, HARD_GAPS, HARD_TIE, _shipped, hard_scenes
from scenarios._route_graph import k_shortest_routes


def _gaps(scn) -> np.ndarray:
    """Free widths between every pair of inflated disks (points too)."""
    R = scn.radii + scn.d_safe
    d = np.linalg.norm(scn.centers[:, None] - scn.centers[None], axis=-1)
    iu = np.triu_indices(len(R), 1)
    return (d - R[:, None] - R[None])[iu]


def _check(scn) -> None:
    disks = int(np.sum(scn.radii > 0))
    assert HARD_DISKS[0] <= disks <= HARD_DISKS[1]
    assert np.any(scn.radii[scn.radii > 0] < 0.15) and np.any(scn.radii > 0.4)  # mixed radii
    gaps = _gaps(scn)
    narrow = (gaps >= HARD_GAPS[0] - 1e-12) & (gaps <= HARD_GAPS[1] + 1e-12)
    assert narrow.sum() >= 4  # two walls, a gap on either side of each splitter
    routes = k_shortest_routes(scn, 2)
    tie = routes[1].length / routes[0].length - 1
    assert HARD_TIE[0] <= tie <= HARD_TIE[1]


def test_same_seed_same_scene_and_properties():
    a, b = generate_hard_scenario(4), generate_hard_scenario(4)
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.radii, b.radii)
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(generate_hard_scenario(0).centers, a.centers)
    _check(a)


def test_shipped_files_are_the_generator_output():
    assert hard_scenes() == [f"hard-{i:02d}" for i in range(20)]
    for seed in (0, 4):
        name = f"hard-{seed:02d}"
        text = _shipped().joinpath(f"{name}.toml").read_text(encoding="utf-8")
        assert text == scenario_to_toml(generate_hard_scenario(seed, name=name))


@pytest.mark.slow
@pytest.mark.parametrize("name", [f"hard-{i:02d}" for i in range(20)])
def test_every_shipped_scene_has_the_properties(name):
    text = _shipped().joinpath(f"{name}.toml").read_text(encoding="utf-8")
    scn = scenario_from_toml(text, "generated")
    _check(scn)
    assert text == scenario_to_toml(generate_hard_scenario(int(name[5:]), name=name))


def test_generated_kind_reads_a_shipped_scene():
    options = GENERATED.parse({"generated": "hard-04"}, "study", None)
    problem = GENERATED.build(options)
    assert problem.scenario.name == "hard-04" and problem.dim == 20
    assert GENERATED.identity(options)["scenario"] == "hard-04"
    with pytest.raises(InputError, match="generated"):
        GENERATED.parse({"generated": "hard-99"}, "study", None)
