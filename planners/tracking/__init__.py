"""Tracking of a planned centre path by a swarm of robots (docs/model.md section 5).

Model, for ``M`` point-mass robots in the plane::

    x_i' = v_i
    m v_i' = u_ext_i + u_in_i - b v_i
    u_ext_i = - k_p (x_i - x_d(t)) - k_d (v_i - x_d'(t))
    u_in_i  = - sum_{j != i} [g_a(|x_i - x_j|) - g_r(|x_i - x_j|)] (x_i - x_j)

``u_ext`` is PD tracking of the reference ``x_d(t)``, ``b`` viscous damping, and
``u_in`` the attraction/repulsion interaction of Gazi and Passino (2003), with
``g_a(y) = a`` and ``g_r(y) = b_r exp(-y^2 / c)`` by default: attraction wins at long
range, repulsion at short range, and two free robots settle at
:func:`equilibrium_spacing`. The interaction forces are odd in ``x_i - x_j``, so they
cancel in the sum and the swarm centre ``x = mean_i x_i`` obeys the linear ODE::

    m x'' + (k_d + b) x' + k_p x = k_p x_d + k_d x_d'

exactly, whatever the interaction; the formation relative to the centre,
``e_i = x_i - x``, obeys ``m e_i'' = -k_p e_i - (k_d + b) e_i' + u_in_i`` whatever the
reference does (:func:`formation_margin`).

Robots may have disc bodies of radius :attr:`TrackingParams.robot_radius`: the dynamics
are those of the centres, and the safety metrics (:class:`TrackingMetrics`) measure
clearances and gaps from the body surfaces. A flight is ``safe`` when every body keeps a
required clearance (the scenario's ``d_safe``, or a declared fraction of it) from every
obstacle, stays inside the map, and the robots keep apart; ``max_excursion`` measures from
the flight the room the bodies took beside the centre path (:mod:`._safety`).

The reference is any object with ``duration``, ``position(t)`` and ``velocity(t)``
(:class:`Reference`); :class:`PathReference` moves along a dense polyline (e.g. a
sampled spline) at constant speed by arc length. :func:`simulate` integrates the model
(RK4 or semi-implicit Euler) and returns a :class:`TrackingResult` with its
:class:`TrackingMetrics`. It refuses a time step outside the integrator's stability region
for the closed-loop controller (:func:`stable_dt`, derived from the closed-loop eigenvalues)
and reports a flight whose errors exceed a declared bound as ``diverged``.

Array layout: the public kernels (:func:`interaction_forces`, :func:`pd_control`,
:func:`accelerations`) take robots along axis -2 and the two coordinates along axis -1,
``X`` of shape ``(M, 2)``; the integrator runs the same arithmetic coordinate-major,
state ``(4, M)``. Pairwise differences are formed for blocks of robots, so the
temporaries stay within :data:`PAIR_BLOCK_BYTES` for any ``M``; the stored trajectory
of a run is limited to :data:`MAX_TRAJECTORY_BYTES`.

This package imports nothing from ``scenarios`` or ``analysis``.
"""

from ._formation import formation_margin
from ._layouts import simulate_layouts
from ._metrics import TrackingMetrics, TrackingResult, tracking_metrics
from ._model import (
    PAIR_BLOCK_BYTES,
    TrackingParams,
    accelerations,
    equilibrium_spacing,
    interaction_forces,
    pd_control,
)
from ._reference import MAX_SPEED, PathReference, Reference
from ._safety import EXCURSION_STEP, path_distance
from ._simulate import (
    MAX_ROBOTS,
    MAX_STEPS,
    MAX_TRAJECTORY_BYTES,
    METHODS,
    fit_spawn,
    simulate,
    spawn_disc,
)
from ._stability import check_step, stable_dt

__all__ = [
    "MAX_ROBOTS",
    "MAX_SPEED",
    "MAX_STEPS",
    "MAX_TRAJECTORY_BYTES",
    "METHODS",
    "EXCURSION_STEP",
    "PAIR_BLOCK_BYTES",
    "PathReference",
    "Reference",
    "TrackingMetrics",
    "TrackingParams",
    "TrackingResult",
    "accelerations",
    "equilibrium_spacing",
    "fit_spawn",
    "formation_margin",
    "interaction_forces",
    "path_distance",
    "pd_control",
    "check_step",
    "simulate",
    "simulate_layouts",
    "spawn_disc",
    "stable_dt",
    "tracking_metrics",
]
