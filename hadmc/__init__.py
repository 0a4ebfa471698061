"""HaDMC: the paper's hybrid-action decoder with mutual learning (see docs/hadmc.md)."""
