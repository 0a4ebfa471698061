"""The one seeding block: every random draw of a training run comes from these generators.

No global RNG is touched (no ``torch.manual_seed``, no ``np.random.seed``), so two runs in
one process, or a run beside a test, cannot disturb each other.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np
import torch


@dataclasses.dataclass
class Generators:
    """numpy and torch generators of one run, derived from one seed."""

    numpy: np.random.Generator
    torch: torch.Generator

    def state_dict(self) -> dict[str, Any]:
        """Checkpointable state (plain strings and tensors, safe for ``weights_only``)."""
        return {"numpy": json.dumps(self.numpy.bit_generator.state), "torch": self.torch.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.numpy.bit_generator.state = json.loads(state["numpy"])
        self.torch.set_state(state["torch"])


def make_generators(seed: int) -> Generators:
    """Independent numpy and torch streams for ``seed`` (torch's is seeded from numpy's)."""
    rng = np.random.default_rng(seed)
    gen = torch.Generator(device="cpu")
    gen.manual_seed(int(rng.integers(2**62)))
    return Generators(rng, gen)


def numpy_state(rng: np.random.Generator) -> str:
    """A numpy generator's state as a JSON string (for checkpoints)."""
    return json.dumps(rng.bit_generator.state)


def set_numpy_state(rng: np.random.Generator, state: str) -> None:
    rng.bit_generator.state = json.loads(state)
