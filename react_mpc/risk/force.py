"""Field value and field force at the ego (paper eq. 8–12), by automatic differentiation.

The paper's eq. 10–11 approximate ∂U_ij/∂x by differentiating only the Gaussian
factor; they drop the derivative of the directional term (cos θ depends on position)
and, for a rotated ellipse, the cross terms. :func:`field_force` is the exact −∇U_a.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import numpy as np

from ..params import FieldParameters, RiskParameters
from ..scene import EgoState, Participant, Road
from .field import boundary_weights, field_function
from .inputs import resolve_scene
from .riskmap import participant_rows


@lru_cache(maxsize=32)
def _compiled(params: FieldParameters, n_participants: int, n_boundaries: int):
    return field_function(params, n_participants, n_boundaries)


def field_and_force(
    ego: EgoState,
    participants: Sequence[Participant] = (),
    road: Road | None = None,
    *,
    parameters: RiskParameters | str = "default",
) -> tuple[float, np.ndarray]:
    """(U_a [J], F_a = −∇U_a [J/m]) at the ego's position and velocity."""
    ego, others, road, params = resolve_scene(ego, participants, road, parameters)
    offsets, markings = zip(*road.boundaries())
    function = _compiled(params.field, len(others), len(offsets))
    rows = participant_rows(others).T
    u, force = function(
        np.array([ego.x, ego.y]), ego.velocity, np.array([ego.length, ego.width, ego.mass]), rows,
        np.array(road.frame_at(ego.x, ego.y)), np.array(offsets),
        np.array(boundary_weights(markings, params.field)),
    )
    return float(u), np.asarray(force).ravel()
