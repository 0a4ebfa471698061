"""The action decoder's three losses (paper eqs. L1, L2, L3).

``f_B`` (binary cross entropy) is computed from logits: the same loss as BCE after a
sigmoid, without its saturation.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def reconstruction_loss(
    emb_hat: torch.Tensor, emb: torch.Tensor, con_hat: torch.Tensor, con: torch.Tensor, alpha1: float
) -> torch.Tensor:
    """L1 = alpha1 MSE(a_emb_hat, a_emb) + (1 - alpha1) MSE(a_con_hat, a_con)."""
    return alpha1 * F.mse_loss(emb_hat, emb) + (1.0 - alpha1) * F.mse_loss(con_hat, con)


def discriminator_loss(code_logits: torch.Tensor, prior_logits: torch.Tensor, alpha2: float) -> torch.Tensor:
    """L2 = alpha2 BCE(D(h, .), 0) + (1 - alpha2) BCE(D(h', .), 1), h' ~ N(0, 1) the prior."""
    fake = F.binary_cross_entropy_with_logits(code_logits, torch.zeros_like(code_logits))
    real = F.binary_cross_entropy_with_logits(prior_logits, torch.ones_like(prior_logits))
    return alpha2 * fake + (1.0 - alpha2) * real


def encoder_adversarial_loss(code_logits: torch.Tensor) -> torch.Tensor:
    """L3 = BCE(D(h, .), 1): the encoder is pushed to make codes the discriminator takes for prior samples."""
    return F.binary_cross_entropy_with_logits(code_logits, torch.ones_like(code_logits))
