"""Turn optimal legs into the env's stage actions (SPEC 8 stage dicts).

Early dispatch: the charger picks the leg's end point in the first stage after a charge,
so it leaves together with the drone. Just-in-time charging: each stop charges exactly
what the next leg needs beyond the energy the drone arrives with (docs/optimal.md, fact 2).
Observation time of a leg is spread over its PoIs from the first one on, each from tau_min
up to tau_max; every split gives the same utility because zeta_i / tau_max_i = 1 / S.
"""

from __future__ import annotations

from collections.abc import Sequence

from baselines.optimal.model import Leg, Model
from drone_charger_marl.env import CHARGER, DRONE

Stage = dict[str, list[float]]


def split_observation(model: Model, leg: Leg) -> list[float]:
    """Observation time of each PoI of ``leg``: tau_min each, the rest filled in order."""
    taus = [float(model.tau_min[i]) for i in range(leg.first, leg.stop)]
    extra = leg.observe - sum(taus)
    for k, i in enumerate(range(leg.first, leg.stop)):
        add = min(max(extra, 0.0), float(model.tau_max[i]) - taus[k])
        taus[k] += add
        extra -= add
    return taus


def legs_to_stages(model: Model, legs: Sequence[Leg]) -> list[Stage]:
    """The stage trace that executes ``legs`` in the simulator."""
    stages: list[Stage] = []
    energy = model.capacity
    charger = 0
    for n_leg, leg in enumerate(legs):
        target = charger if leg.end is None else leg.end
        for tau in split_observation(model, leg):
            stages.append({DRONE: [1, tau], CHARGER: [target, 0.0]})
            charger = target
        energy -= model.leg_energy(leg)
        if leg.end is None:
            stages.append({DRONE: [1, 0.0], CHARGER: [charger, 0.0]})
            break
        following = legs[n_leg + 1]
        need = model.leg_energy(following)
        arrival = max(energy, 0.0)
        charge = max(0.0, need - arrival) / model.gamma_c
        stages.append({DRONE: [0, 0.0], CHARGER: [leg.end, charge]})
        charger = leg.end
        energy = arrival + model.gamma_c * charge
    return stages
