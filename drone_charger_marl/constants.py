"""Benchmark constants of SPEC v1, with their units, in one place.

Every number that changes a score lives here (or in a validated config built from
these defaults); ``step()`` contains no magic numbers.
"""

from __future__ import annotations

SPEC_VERSION = "v1"
"""Version of the benchmark contract; bumped whenever a score could change."""

# --- World (SPEC 1) -------------------------------------------------------------------
AREA_SIZE = 1000.0
"""Side of the square area [0, AREA_SIZE]^2, in distance units."""
DEPOT = (500.0, 500.0)
"""Depot c0 (also charging point 0), in distance units."""

DRONE_SPEED = 25.0
"""Drone speed, distance units per time unit."""
CHARGER_SPEED = 10.0
"""Charger speed, distance units per time unit."""
CAPACITY = 60.0
"""Drone battery capacity e, energy units."""
GAMMA_F = 1.0
"""Flight consumption, energy per time unit in the air."""
GAMMA_O = 1.0
"""Observation consumption, energy per time unit hovering."""
GAMMA_C = 6.0
"""Charging rate of the charger, energy per time unit."""
TAU_MIN = 4.0
"""Minimum useful observation time of every PoI, time units."""
TAU_MAX_CHOICES = (6.0, 7.0, 8.0)
"""tau_max of each PoI is drawn uniformly from these, time units."""

# --- Deployments (SPEC 2) -------------------------------------------------------------
CP_RADIUS_TYPE_A = 30.0
"""Type-A charging points lie uniformly within this radius of a PoI, distance units."""
MIN_DIST_FACTOR = 0.5
"""PoIs keep pairwise distance >= MIN_DIST_FACTOR * AREA_SIZE / sqrt(n)."""
COORD_DECIMALS = 3
"""Coordinates are rounded to this many decimals as they are drawn (exact JSON)."""
MAX_REDRAWS = 10_000
"""Bound on resampling (one point, or a whole infeasible deployment)."""

SCENARIO_SIZES = {
    "SA1": ("A", 10, 4),
    "SA2": ("A", 20, 8),
    "SA3": ("A", 30, 12),
    "SA4": ("A", 40, 16),
    "SR1": ("R", 10, 4),
    "SR2": ("R", 20, 8),
    "SR3": ("R", 30, 12),
    "SR4": ("R", 40, 16),
}
"""scenario -> (type, n PoIs, m charging points including the depot)."""
SCENARIOS = tuple(SCENARIO_SIZES)
SPLITS = ("train", "test")
SPLIT_SIZES = {"train": 100, "test": 50}
TRAIN_DISTRIBUTIONS = ("split", "generator")
"""Where a learner's training deployments come from (SPEC v1.1 ``train_distribution``): the
scenario's standard train split, or fresh deployments of its own generator, seeds disjoint from
the standard set's (``standard_set.generator_deployments``)."""

# --- Stages (SPEC 3) ------------------------------------------------------------------
TRUNCATION_FACTOR = 3
"""An episode is truncated after TRUNCATION_FACTOR * (n + 1) stages."""
ENERGY_EPS = 1e-9
"""Energy tolerance of feasibility comparisons (a move that needs e_x + 1e-9 is allowed,
so an exactly-planned schedule is not failed by floating-point rounding)."""

# --- Reward (SPEC 5) ------------------------------------------------------------------
XI1_NUMERATOR = 1.0
"""Numerator of xi1 = XI1_NUMERATOR / delta_t1 (the paper's equations: 1)."""
XI2 = 0.2
XI3 = -20.0
XI4 = 40.0

# --- Joint view (SPEC 7) --------------------------------------------------------------
DQN_TIMES = (4.0, 6.0, 8.0)
"""Time choices of the paper's DQN adaptation, time units."""

# --- Observations ---------------------------------------------------------------------
TIME_SCALE_PER_POI = 40.0
"""Clocks are observed divided by TIME_SCALE_PER_POI * (n + 1) time units, which keeps a
finished schedule's clock at about 1 or below (measured: docs/environment.md)."""
