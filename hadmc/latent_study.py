"""The paper's latent-dimension study: how evenly the decoder spreads uniform latent samples.

For each (kappa1, kappa2) of a grid, a decoder is pre-trained (same data, same seed, same
steps for every cell), then 10,000 latent pairs are drawn uniformly in [-1, 1] (rounded to
four decimals, as in the paper) and decoded without a mask. The score of the embedding
table is the variance of the frequencies of its 2m outputs; the AAE's continuous output u
is counted in ``bins`` equal bins of [-1, 1] and scored the same way. Lower is better.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from baselines.common.seeding import make_generators
from baselines.common.splits import train_eval_split
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from hadmc.agent import build_decoder
from hadmc.config import HaDMCConfig
from hadmc.pretrain import DecoderTrainer, collect_random_transitions


@dataclasses.dataclass(frozen=True)
class LatentStudy:
    scenario: str
    kappa1: tuple[int, ...]
    kappa2: tuple[int, ...]
    table_variance: np.ndarray
    """[i, j]: variance of the table's output frequencies for kappa1[i], kappa2[j]."""
    aae_variance: np.ndarray
    """[i, j]: variance of the AAE's binned output frequencies."""

    def to_csv(self, path: str | pathlib.Path) -> None:
        lines = ["kappa1,kappa2,table_variance,aae_variance"]
        for i, k1 in enumerate(self.kappa1):
            for j, k2 in enumerate(self.kappa2):
                lines.append(
                    f"{k1},{k2},{float(self.table_variance[i, j])!r},{float(self.aae_variance[i, j])!r}"
                )
        pathlib.Path(path).write_text("\n".join(lines) + "\n")

    @classmethod
    def from_csv(cls, scenario: str, path: str | pathlib.Path) -> LatentStudy:
        """The study ``to_csv`` wrote (a report reuses it instead of pre-training the grid again)."""
        rows = [ln.split(",") for ln in pathlib.Path(path).read_text().splitlines()[1:] if ln.strip()]
        if not rows or any(len(r) != 4 for r in rows):
            raise ConfigError(f"latent study file ({str(path)!r}) is not a to_csv() table.")
        k1 = tuple(sorted({int(r[0]) for r in rows}))
        k2 = tuple(sorted({int(r[1]) for r in rows}))
        table, aae = np.full((len(k1), len(k2)), np.nan), np.full((len(k1), len(k2)), np.nan)
        for r in rows:
            i, j = k1.index(int(r[0])), k2.index(int(r[1]))
            table[i, j], aae[i, j] = float(r[2]), float(r[3])
        return cls(scenario, k1, k2, table, aae)

    def plot(self, path: str | pathlib.Path) -> None:
        """The paper's two heatmaps side by side (rows kappa1, columns kappa2)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
        for ax, values, title in (
            (axes[0], self.table_variance, "by embedding table"),
            (axes[1], self.aae_variance, "by AAE"),
        ):
            im = ax.imshow(values, origin="lower", cmap="viridis", aspect="auto")
            ax.set_xticks(range(len(self.kappa2)), [str(k) for k in self.kappa2])
            ax.set_yticks(range(len(self.kappa1)), [str(k) for k in self.kappa1])
            ax.set_xlabel("kappa2 (size of x)")
            ax.set_ylabel("kappa1 (size of z)")
            ax.set_title(f"{title} ({self.scenario})")
            fig.colorbar(im, ax=ax, label="variance of output frequencies")
        fig.savefig(path, dpi=120)
        plt.close(fig)


def frequency_variance(values: np.ndarray, categories: int) -> float:
    """Variance of the frequencies (fractions of ``values``) of each of ``categories`` outputs."""
    return float(np.var(np.bincount(values, minlength=categories) / len(values)))


def latent_study(
    scenario: str,
    kappa1: Sequence[int],
    kappa2: Sequence[int],
    base: HaDMCConfig,
    seed: int = 0,
    samples: int = 10_000,
    bins: int = 20,
    progress: bool = True,
) -> LatentStudy:
    """Run the study on ``scenario`` with ``base``'s pre-training lengths; see the module docstring."""
    if not kappa1 or not kappa2 or min(*kappa1, *kappa2) < 1:
        raise ConfigError(
            f"kappa1 ({list(kappa1)}) and kappa2 ({list(kappa2)}) must be non-empty lists of integers >= 1."
        )
    if samples < 1 or bins < 1:
        raise ConfigError(f"samples ({samples}) and bins ({bins}) must be >= 1.")
    torch.set_num_threads(1)
    train_deps, _ = train_eval_split(scenario, base.eval_deployments)
    env = JointEnv(deployments=train_deps)
    obs_dim, k = int(env.observation_space.shape[0]), 2 * env.m
    data = collect_random_transitions(env, base.pretrain_buffer_size, np.random.default_rng(seed), seed)
    table_var = np.zeros((len(kappa1), len(kappa2)))
    aae_var = np.zeros_like(table_var)
    cells = [(i, j) for i in range(len(kappa1)) for j in range(len(kappa2))]
    for i, j in tqdm(cells, disable=not progress, desc=f"latent study {scenario}"):
        cfg = dataclasses.replace(base, kappa1=int(kappa1[i]), kappa2=int(kappa2[j]), variant="full")
        gens = make_generators(seed)
        decoder = build_decoder(cfg, obs_dim, env.m, gens.torch)
        trainer = DecoderTrainer(decoder, cfg, gens.torch, torch.device("cpu"))
        trainer.fit(data, cfg.pretrain_steps, gens.numpy)
        trainer.fix_latent_bounds(data)
        z = np.round(gens.numpy.uniform(-1.0, 1.0, size=(samples, cfg.kappa1)), 4)
        x = np.round(gens.numpy.uniform(-1.0, 1.0, size=(samples, cfg.kappa2)), 4)
        with torch.no_grad():
            a_dis = decoder.discrete(torch.as_tensor(z, dtype=torch.float32)).numpy()
            u = decoder.continuous(torch.as_tensor(x, dtype=torch.float32)).numpy()
        table_var[i, j] = frequency_variance(a_dis, k)
        aae_var[i, j] = frequency_variance(
            np.minimum(((u + 1.0) / 2.0 * bins).astype(np.int64), bins - 1), bins
        )
    return LatentStudy(
        scenario, tuple(int(v) for v in kappa1), tuple(int(v) for v in kappa2), table_var, aae_var
    )
