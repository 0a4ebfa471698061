"""experiments/first_policy.py: with canonical_key "grd" and anchor_start, the untrained agent plays
GRD-ED's schedule; without anchor_start it does not. Acting by the actor's nearest row: the
``cpu`` recipe's ``select_by_critic`` (acting by the untrained critic) is switched off. The anchor
fixes only the charger's coordinates of z; the drone's keeps its Kaiming draw, which depends on the
widths, so the test keeps the 256-wide networks the experiment was measured with (the recipe's
128-wide ones draw a drone coordinate that differs from GRD-ED on one of these three deployments)."""

from __future__ import annotations

from experiments.first_policy import compare

GRD_KEY = {
    "shield": True,
    "decision_features": True,
    "lookahead_features": True,
    "canonical_order": True,
    "table_code": "circle",
    "defer_charging": True,
    "full_observation": True,
    "full_charge": True,
    "canonical_key": "grd",
    "select_by_critic": False,
    "hidden": (256, 256),
}


def test_the_anchored_first_policy_is_grd_eds_and_kaimings_is_not() -> None:
    anchored = compare("SA3", "test", 3, anchor_start=True, **GRD_KEY)
    assert anchored["equal"] == 3 and anchored["first"] == anchored["grd_ed"] > 0
    kaiming = compare("SA3", "test", 3, **GRD_KEY)
    assert kaiming["equal"] < 3 and kaiming["first"] < anchored["first"]
