"""How well can HaDMC's actor copy GRD-ED? Offline cloning, then agreement on held-out deployments.

Builds the `cpu` HaDMC (with the shield, its memory and the decision features, as the
demonstration runs in docs/hadmc.md) on the train split, pre-trains its decoder, lets GRD-ED play
one episode per training deployment through the decoder (``hadmc.demonstrations``), then trains
the actor on those (state, latent action) pairs by plain regression (no critic), and plays it on
the held-out train deployments. Prints the cloned policy's objective beside GRD's and GRD-ED's on
those deployments, and how often its decoded action agrees with GRD-ED's in the states it reaches:
the drone's part (observe or charge), the whole joint action, and the charger's target when both
observe (where GRD-ED's gain over GRD comes from: it sends the charger ahead to the next
rendezvous, which depends on GRD's route several stages on).

    python experiments/clone_grd_ed.py --scenario SA4 --steps 2000 [--lookahead] [--freeze-table]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from baselines.common.evaluation import evaluate_objective
from baselines.common.loop import LoopConfig
from baselines.common.seeding import make_generators
from baselines.grd import GRDPolicy
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.joint import JointEnv, split_joint
from hadmc.agent import HaDMCAgent, build_for_scenario
from hadmc.config import budget_config
from hadmc.demonstrations import DEMONSTRATORS, collect_demonstrations
from hadmc.pretrain import DecoderTrainer, collect_random_transitions


def agreement(agent: HaDMCAgent, deployments: list, m: int) -> dict[str, float]:
    """Along the agent's greedy episodes: shares of stages where its move matches GRD-ED's."""
    env = JointEnv(deployments=deployments, reward="sparse")
    drone = joint = charger = stages = both_observe = 0
    for d in deployments:
        obs, info = env.reset(options={"deployment": d})
        while True:
            label = DEMONSTRATORS["GRD-ED"](env.sim)
            action = agent.greedy(obs, info["action_mask"])
            if label is not None:
                (a_l, c_l), (a_p, c_p) = split_joint(label[0], m), split_joint(action[0], m)
                stages += 1
                drone += a_l == a_p
                joint += a_l == a_p and c_l == c_p
                if a_l == a_p == 1:
                    both_observe += 1
                    charger += c_l == c_p
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                break
    return {
        "stages": stages,
        "drone part agrees": drone / stages,
        "joint action agrees": joint / stages,
        "charger target agrees (both observe)": charger / max(both_observe, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="SA4")
    ap.add_argument("--steps", type=int, default=2000, help="regression steps (batch 256, Adam 1e-3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lookahead", action="store_true", help="with the lookahead_features option")
    ap.add_argument("--freeze-table", action="store_true", help="with the freeze_table option")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    cfg = budget_config(
        "cpu",
        40_000,
        recipe=False,  # the plain cpu preset, on which this study was made
        shield=True,
        shield_memory=True,
        decision_features=True,
        lookahead_features=args.lookahead,
        freeze_table=args.freeze_table,
        demonstrations="GRD-ED",
        reward="sparse",
    )
    gens = make_generators(args.seed)
    setup = build_for_scenario(cfg, args.scenario, gens, torch.device("cpu"))
    agent, env, train, held_out = setup.agent, setup.env, setup.train, setup.held_out
    data = collect_random_transitions(env, cfg.pretrain_buffer_size, gens.numpy, args.seed)
    trainer = DecoderTrainer(agent.decoder, cfg, gens.torch, torch.device("cpu"))
    trainer.fit(data, cfg.pretrain_steps, gens.numpy)
    trainer.fix_latent_bounds(data)
    loop_cfg = LoopConfig(
        total_steps=cfg.total_steps, learning_starts=1, eval_every=1, checkpoint_every=1, reward_scale=1000.0
    )
    demos, scalars = collect_demonstrations("GRD-ED", agent, env, train, loop_cfg)
    print(f"{args.scenario}: {len(demos)} demonstrated transitions; {scalars}")
    actor = agent.td3.actor
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    obs = torch.from_numpy(demos.obs[: len(demos)])
    target = torch.from_numpy(demos.action[: len(demos)])
    for _ in range(args.steps):
        idx = torch.from_numpy(gens.numpy.integers(0, len(demos), 256))
        loss = torch.nn.functional.mse_loss(actor(obs[idx]), target[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    cloned = evaluate_objective(agent.greedy, held_out)
    grd = np.mean([run_episode(GRDPolicy(), d).metrics["objective"] for d in held_out])
    grd_ed = np.mean([run_episode(GRDEDPolicy(), d).metrics["objective"] for d in held_out])
    print(f"regression loss after {args.steps} steps: {loss.item():.4f}")
    print(
        f"held-out ({len(held_out)} train deployments): cloned {cloned['eval/objective']:.6f} "
        f"(success {cloned['eval/success_rate']:.2f}), GRD {grd:.6f}, GRD-ED {grd_ed:.6f}"
    )
    for key, value in agreement(agent, held_out, env.m).items():
        print(f"  {key}: {value:.3f}" if isinstance(value, float) else f"  {key}: {value}")
    print(f"wall {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
