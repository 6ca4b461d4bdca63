"""Figures of one call agree: one colour per solver in all of them, log axes wherever the
values span decades (down to 1e-29, an exact optimum included), and no legend entry
without a curve."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from analysis.evidence import (  # noqa: E402
    aggregated_ecdf,
    box_plot,
    convergence_plot,
    ecdf_plot,
    save_figures,
    solver_colors,
    summary_figures,
)
from analysis.report import convergence_figure, ecdf_figure  # noqa: E402

COLUMNS = ["problem", "solver", "run", "iteration", "nfev", "best"]


def _study(order_by_problem: dict[str, list[str]], finals: dict[str, float]):
    """History and runs: each solver's best falls geometrically from 1 to its final value
    in 10 steps (an exact 0 stays 0 at the last step); solvers appear in the given order."""
    hist, runs = [], []
    for problem, solvers in order_by_problem.items():
        for solver in solvers:
            for run in range(3):
                final = finals[solver] * (1 + run)
                path = np.geomspace(1.0, final or 1e-300, 10)
                path[-1] = final
                hist += [(problem, solver, run, k + 1, 10 * (k + 1), b) for k, b in enumerate(path)]
                runs.append((problem, solver, run, final, final, "ok", 0.0))
    history = pd.DataFrame(hist, columns=COLUMNS)
    cols = ["problem", "solver", "run", "fun", "error", "status", "f_opt"]
    return pd.DataFrame(runs, columns=cols), history


@pytest.fixture
def captured(monkeypatch):
    """The figures a call saves, by file name, instead of writing them."""
    figures: dict[str, Figure] = {}

    def savefig(fig, path, **kwargs):
        figures[str(getattr(path, "name", path))] = fig
        open(path, "wb").close()

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figures


def _line_colours(ax) -> dict[str, str]:
    return {ln.get_label(): to_hex(ln.get_color()) for ln in ax.lines if ln.get_label()[0] != "_"}


def _box_colours(ax) -> dict[str, str]:
    names = [t.get_text() for t in ax.get_xticklabels()]
    faces = [to_hex(b.get_facecolor(), keep_alpha=False) for b in ax.patches]
    return dict(zip(names, faces, strict=True))


def test_solver_colors_is_a_stable_assignment():
    assert solver_colors(["vpso", "pso", "vpso"]) == {"pso": "tab:blue", "vpso": "tab:orange"}
    many = solver_colors(f"s{k:02d}" for k in range(25))
    assert len(set(list(many.values())[:20])) == 20  # distinct up to 20 solvers
    assert solver_colors(["b", "a"]) == solver_colors(["a", "b"])


def test_one_colour_per_solver_in_every_figure_of_a_plot_call(tmp_path, captured):
    # Solvers appear in another order on each problem, and "cma" has no history on "g":
    # neither may change a solver's colour.
    order = {"f": ["vpso", "pso", "cma"], "g": ["pso", "vpso"], "h": ["cma", "vpso", "pso"]}
    runs, history = _study(order, {"pso": 1e-3, "vpso": 1e-8, "cma": 1e-5})
    runs = runs[~((runs["problem"] == "g") & (runs["solver"] == "cma"))]
    save_figures(runs, history, tmp_path)
    summary_figures(SimpleNamespace(runs=runs, history=history), tmp_path, skipped=[])
    want = {s: to_hex(c) for s, c in solver_colors(["pso", "vpso", "cma"]).items()}
    seen = 0
    for name, fig in captured.items():
        if name == "critical_difference.png":
            continue  # drawn by _ranking, which does not colour solvers
        ax = fig.axes[0]
        got = _box_colours(ax) if name.startswith("box_") else _line_colours(ax)
        assert got and got == {s: want[s] for s in got}, name
        seen += 1
    assert seen == 3 * 3 + 1  # per problem three figures, and the aggregated ECDF


def test_one_colour_per_solver_in_the_reports_figure_1_and_ecdf(tmp_path, captured):
    # The report's Figure 1 drew solvers in the order of the history, its ECDF sorted:
    # vpso was orange in one and a later colour in the other.
    solvers = ["vpso", "pso", "pso-vmatch"]
    runs, history = _study(
        {p: solvers for p in ("a", "b")}, {"pso": 1e-3, "vpso": 1e-8, "pso-vmatch": 1e-5}
    )
    convergence_figure(history, runs, ["a", "b"], solvers, tmp_path)
    ecdf_figure(history, runs, {"both": ["a", "b"]}, solvers, tmp_path)
    fig1, ecdf = captured["figure1_convergence.png"], captured["ecdf.png"]
    colours = [_line_colours(ax) for ax in (*fig1.axes[:2], ecdf.axes[0])]
    assert colours[0] == colours[1] == colours[2] and len(colours[0]) == 3


# ----------------------------------------------------------------- values spanning decades
def test_box_plot_of_errors_from_1e_29_to_1e_2_is_logarithmic():
    # The values, 3.6e-3 down to 2.5e-29, beside an exact 0: drawn on a linear axis
    # labelled `fun` before, since a 0 cannot sit on a log axis.
    runs = pd.DataFrame(
        {
            "problem": "sphere",
            "solver": ["pso"] * 3 + ["vpso"] * 3,
            "run": [0, 1, 2] * 2,
            "error": [3.6e-3, 1e-2, 2e-3, 2.5e-29, 0.0, 1e-20],
            "status": "ok",
        }
    )
    ax = box_plot(runs, "sphere", "error")
    assert ax.get_yscale() == "log"
    assert ax.get_ylabel() == "f - f* (error) (0 drawn at 1e-30)"
    drawn = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in ax.lines])
    assert drawn.min() == pytest.approx(1e-30) and drawn.max() == pytest.approx(1e-2)
    no_zero = runs[runs["error"] > 0]
    ax = box_plot(no_zero, "sphere", "error")
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "f - f* (error)"


def test_plot_draws_the_error_where_f_star_is_known(tmp_path, captured):
    runs, history = _study({"f": ["pso", "vpso"]}, {"pso": 3.6e-3, "vpso": 2.5e-29})
    save_figures(runs, history, tmp_path)
    ax = captured["box_f.png"].axes[0]
    assert ax.get_yscale() == "log" and ax.get_ylabel().startswith("f - f* (error)")


def test_convergence_draws_the_real_gaps_below_1e_12():
    # The median of VPSO ends at 5e-29 (runs 2.5e-29, 5e-29, 7.5e-29): formerly clipped at
    # 1e-12 without a word.
    runs, history = _study({"f": ["pso", "vpso"]}, {"pso": 3.6e-3, "vpso": 2.5e-29})
    ax = convergence_plot(history, "f", f_opt=0.0)
    vpso = next(ln for ln in ax.lines if ln.get_label() == "vpso")
    assert vpso.get_ydata()[-1] == pytest.approx(5e-29)
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "best - f*"
    runs, history = _study({"f": ["pso", "vpso"]}, {"pso": 3.6e-3, "vpso": 0.0})
    ax = convergence_plot(history, "f", f_opt=0.0)
    assert ax.get_ylabel().startswith("best - f* (0 drawn at 1e-")
    assert np.nanmin(np.concatenate([ln.get_ydata() for ln in ax.lines])) > 0
    ax = convergence_plot(history, "f", f_opt=0.0, floor=1e-12)  # an explicit clip says so
    assert ax.get_ylabel() == "best - f* (below 1e-12 drawn at it)"


def test_ecdf_axes_are_logarithmic_in_evaluations():
    runs, history = _study({"f": ["pso", "vpso"], "g": ["pso", "vpso"]}, {"pso": 1, "vpso": 1})
    assert ecdf_plot(history, "f", [0.5, 1e-3]).get_xscale() == "log"
    targets = {"f": [0.5, 1e-3], "g": [0.5]}
    assert aggregated_ecdf(history, targets).get_xscale() == "log"


# ------------------------------------------------------------------ legend entries drawn
def test_solver_without_history_has_no_legend_entry_and_is_named():
    # An OMPL planner records its answer only: one point per run, no curve to draw.
    runs, history = _study({"p": ["pso", "vpso"]}, {"pso": 13.0, "vpso": 12.5})
    bitstar = pd.DataFrame(
        [("p", "bitstar-1s", r, 1, 1, 13.1 + r) for r in range(3)], columns=COLUMNS
    )
    ax = convergence_plot(pd.concat([history, bitstar], ignore_index=True), "p")
    assert [ln.get_label() for ln in ax.lines] == ["pso", "vpso"]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["pso", "vpso"]
    assert "no evaluation history" in ax.get_title() and "bitstar-1s" in ax.get_title()


def test_the_toolkits_solvers_keep_their_colour_whatever_else_a_figure_shows():
    alone = solver_colors(["vpso", "graph+ipopt"])
    crowd = solver_colors(["a", "vpso", "cmaes", "graph+ipopt", "bitstar-1s", "z"])
    assert alone == {s: crowd[s] for s in alone}
    assert solver_colors(["vpso-reflect", "vpso"])["vpso-reflect"] == crowd["vpso"]
    assert len(set(crowd.values())) == len(crowd)  # the others take the colours left free
