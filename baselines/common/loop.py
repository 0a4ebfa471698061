"""The off-policy training loop: act, store, update, evaluate, checkpoint.

Checkpoints are taken only between episodes (the first episode end after every
``checkpoint_every`` steps), so the environment needs no mid-episode snapshot: the run's
whole state is the agent, the replay buffer, the generators, the env's deployment-drawing
RNG and the counters below. A resumed run therefore repeats the uninterrupted one exactly
(on CPU), and a kill loses at most the steps since the last checkpoint.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from tqdm.auto import tqdm

from baselines.common.evaluation import evaluate_objective
from baselines.common.logger import RunLogger
from baselines.common.rate_reward import REFERENCES, rate_stage_reward, reference_rate
from baselines.common.replay import NStepWriter, ReplayBuffer
from baselines.common.seeding import Generators, numpy_state, set_numpy_state
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv


def truncation_penalty(env: JointEnv) -> float:
    """The env's own failure reward for the episode as it stands (SPEC 5): the paper's Case C
    penalty xi3 (n - sum nu), or 0 with the sparse reward.

    Used only by learners that treat a time-limit truncation as a failure in their targets.
    """
    return float(env.sim.failure_reward())


def objective_potential(env: JointEnv) -> float:
    """Phi(s) = u / t of the schedule so far (SPEC 4's objective of the partial schedule; 0 before
    the clock moves): the potential of ``LoopConfig.potential_shaping``."""
    sim = env.sim
    return sim.utility / sim.t_d if sim.t_d > 0.0 else 0.0


def check_learned_reward(reward_scale: Any, progress_reward: Any) -> None:
    """Range checks of the learner-side reward options, shared by every config that carries them."""
    for name, value, positive in (
        ("reward_scale", reward_scale, True),
        ("progress_reward", progress_reward, False),
    ):
        finite = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
        if not finite or value < 0 or (positive and value == 0):
            raise ConfigError(f"{name} ({value!r}) must be a finite number {'> 0' if positive else '>= 0'}.")


def check_rate_reference(rate_reference: Any, potential_shaping: Any) -> None:
    """``rate_reference`` is "" or a known reference, and not combined with potential shaping
    (Phi = u / t would shape towards the ratio the rate reward already decomposes)."""
    if not isinstance(rate_reference, str) or (rate_reference and rate_reference not in REFERENCES):
        raise ConfigError(
            f"rate_reference ({rate_reference!r}) must be '' (off) or one of {sorted(REFERENCES)}."
        )
    if rate_reference and potential_shaping:
        raise ConfigError(
            f"rate_reference ({rate_reference!r}) cannot be combined with potential_shaping (True); turn one off."
        )


def step_and_store(
    env: JointEnv,
    cfg: LoopConfig,
    writer: NStepWriter,
    obs: np.ndarray,
    env_action: tuple[int, np.ndarray],
    stored: np.ndarray,
) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
    """Step ``env`` and write the learner's transition (``stored`` as its action, the reward with
    every learner-side option of ``cfg``); returns the env's step as is."""
    done_before, utility_before, clock_before = env.sim.done, env.sim.utility, env.sim.t_d
    phi_before = objective_potential(env) if cfg.potential_shaping else 0.0
    next_obs, reward, term, trunc, info = env.step(env_action)
    progress = cfg.progress_reward * (env.sim.done - done_before) / env.n
    as_failure = trunc and not term and cfg.truncation_as_failure
    if cfg.rate_reference:
        rate = reference_rate(cfg.rate_reference, env.sim.deployment)
        gained, taken = env.sim.utility - utility_before, env.sim.t_d - clock_before
        learned = rate_stage_reward(rate, gained, taken, utility_before, env.sim.failed or as_failure)
    else:
        learned = reward + (truncation_penalty(env) if as_failure else 0.0)
    if cfg.potential_shaping:
        terminal = term or as_failure
        learned += (0.0 if terminal else cfg.gamma * objective_potential(env)) - phi_before
    learned = cfg.reward_scale * learned + progress
    if as_failure:
        writer.add(obs, stored, learned, next_obs, True, True)
    else:
        writer.add(obs, stored, learned, next_obs, term, term or trunc)
    return next_obs, reward, term, trunc, info


class OffPolicyAgent(Protocol):
    """What the loop needs from an algorithm."""

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        """(env action, the action vector to store in the replay buffer), with exploration noise."""
        ...

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        """The deterministic env action used for evaluation."""
        ...

    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        """One gradient step; losses keyed under ``losses/``."""
        ...


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Lengths and periods of the loop, in environment steps (stages)."""

    total_steps: int
    """Environment steps of training."""
    learning_starts: int
    """Updates start once the replay buffer holds this many transitions."""
    eval_every: int
    """Evaluate the greedy policy on the held-out deployments every this many steps (and at the end)."""
    checkpoint_every: int
    """Checkpoint at the first episode end after every this many steps (and at the end)."""
    log_every: int = 1000
    """Write loss and speed scalars every this many steps."""
    update_every: int = 1
    """One agent update at every env step that is a multiple of this (1: after every step)."""
    truncation_as_failure: bool = False
    """Learner-side only: store a time-limit truncation in the replay buffer as a failure, i.e. with
    the env's own failure reward added to the stage reward (``truncation_penalty``: xi3 (n - sum nu)
    with the paper's reward, 0 with the sparse one) and done = 1 (no bootstrap).
    The env's reward, the logged returns and every metric stay as the env reports them."""
    reward_scale: float = 1.0
    """Learner-side only: the replay buffer stores the reward (with any truncation penalty) times
    this, so that a reward of tiny magnitude (the sparse u(E)/t(E), about 1e-3) gives the critic
    targets of order 1. The logged returns stay as the env reports them."""
    progress_reward: float = 0.0
    """Learner-side only: the replay buffer's reward also gets this times the fraction of the PoIs
    observed in the stage, added after ``reward_scale`` (so a whole episode adds at most this much);
    a dense signal for progress where the env's reward is sparse. 0: none."""
    potential_shaping: bool = False
    """Learner-side only: add gamma Phi(s') - Phi(s) to the stored reward (before ``reward_scale``),
    Phi = u / t of the schedule so far (``objective_potential``) and Phi = 0 at a terminal state
    (also at a truncation stored as a failure). Potential-based shaping (Ng, Harada and Russell,
    1999) leaves the optimal policy of the discounted task unchanged; with the sparse reward every
    stage then says at once how it moved the objective (waiting and detours cost, observing pays).
    Needs ``gamma`` to be the learner's discount."""
    n_step: int = 1
    """Learner-side only: store n-step transitions (``replay.NStepWriter``); 1 is one-step TD."""
    gamma: float = 1.0
    """The learner's discount, which n-step returns need (unused when ``n_step`` is 1)."""
    rate_reference: str = ""
    """Learner-side only: "" (off) or a name in ``rate_reward.REFERENCES`` ("GRD"). The stored
    reward is then Dinkelbach's stage reward (``rate_reward``), utility gained less lam times the
    time taken, lam the reference's objective on the episode's deployment, instead of the env's
    (``reward_scale`` and ``progress_reward`` still apply; ``potential_shaping`` cannot be on)."""

    def __post_init__(self) -> None:
        g = self.gamma
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not 0.0 < g <= 1.0:
            raise ConfigError(f"gamma ({g!r}) must be a number in (0, 1].")
        check_learned_reward(self.reward_scale, self.progress_reward)
        check_rate_reference(self.rate_reference, self.potential_shaping)
        for field in dataclasses.fields(self):  # the float fields are checked above
            value = getattr(self, field.name)
            if field.type == "bool" and not isinstance(value, bool):
                raise ConfigError(f"{field.name} ({value!r}) must be a bool.")
            if field.type == "int" and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ConfigError(f"{field.name} ({value!r}) must be a positive integer.")


@dataclasses.dataclass
class LoopState:
    """Counters of a run; part of every checkpoint."""

    steps: int = 0
    episodes: int = 0
    updates: int = 0
    best_objective: float = -1.0
    next_eval: int = 0
    next_checkpoint: int = 0

    def state_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class OffPolicyLoop:
    """Runs ``agent`` on ``env`` until ``cfg.total_steps``; hooks save checkpoints and the best policy.

    Args:
        env: the joint view over the training deployments.
        agent: the algorithm.
        replay: its replay buffer.
        cfg: lengths and periods.
        gens: the run's generators (the agent draws from the same ones).
        logger: where scalars go.
        eval_deployments: held-out deployments for the periodic evaluation.
        save_checkpoint: called with the loop's state dict; must persist the whole run.
        on_new_best: called with the evaluation scalars when the objective improves.
        seed: seeds the env's deployment draws on a fresh start.
    """

    def __init__(
        self,
        env: JointEnv,
        agent: OffPolicyAgent,
        replay: ReplayBuffer,
        cfg: LoopConfig,
        gens: Generators,
        logger: RunLogger,
        eval_deployments: Sequence[Deployment],
        save_checkpoint: Callable[[dict[str, Any]], None],
        on_new_best: Callable[[dict[str, float]], None],
        seed: int,
    ) -> None:
        self.env, self.agent, self.replay, self.cfg = env, agent, replay, cfg
        self.gens, self.logger = gens, logger
        self.eval_deployments = list(eval_deployments)
        self.save_checkpoint_hook, self.on_new_best = save_checkpoint, on_new_best
        self.seed = seed
        # pending stages are flushed at every episode end, so it is empty when a checkpoint is written
        self.writer = NStepWriter(replay, cfg.n_step, cfg.gamma)
        self.state = LoopState(next_eval=cfg.eval_every, next_checkpoint=cfg.checkpoint_every)
        self._env_rng_state: str | None = None

    def state_dict(self) -> dict[str, Any]:
        return {"counters": self.state.state_dict(), "env_rng": numpy_state(self.env.parallel.np_random)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.state = LoopState(**state["counters"])
        self._env_rng_state = state["env_rng"]

    def _reset_env(self, first: bool) -> tuple[np.ndarray, dict[str, Any]]:
        if first:
            obs, info = self.env.reset(seed=self.seed)
            if self._env_rng_state is None:
                return obs, info
            set_numpy_state(self.env.parallel.np_random, self._env_rng_state)
        return self.env.reset()

    def evaluate(self) -> dict[str, float]:
        scalars = evaluate_objective(self.agent.greedy, self.eval_deployments)
        self.logger.log(self.state.steps, scalars)
        if scalars["eval/objective"] > self.state.best_objective:
            self.state.best_objective = scalars["eval/objective"]
            self.on_new_best(scalars)
        return scalars

    def run(self, progress: bool = True) -> LoopState:
        st, cfg = self.state, self.cfg
        obs, info = self._reset_env(first=True)
        ep_return, ep_len = 0.0, 0
        losses: dict[str, float] = {}
        t0, s0 = time.perf_counter(), st.steps
        bar = tqdm(total=cfg.total_steps, initial=st.steps, disable=not progress, unit="step", smoothing=0.1)
        while st.steps < cfg.total_steps:
            env_action, stored = self.agent.explore(obs, info["action_mask"])
            next_obs, reward, term, trunc, info = step_and_store(
                self.env, cfg, self.writer, obs, env_action, stored
            )
            obs = next_obs
            st.steps += 1
            ep_return += reward
            ep_len += 1
            bar.update(1)
            if len(self.replay) >= cfg.learning_starts and st.steps % cfg.update_every == 0:
                losses = self.agent.update(self.replay)
                st.updates += 1
            if st.steps % cfg.log_every == 0:
                speed = (st.steps - s0) / max(time.perf_counter() - t0, 1e-9)
                self.logger.log(st.steps, {**losses, "charts/steps_per_second": speed})
            if st.steps >= st.next_eval:
                st.next_eval += cfg.eval_every
                scalars = self.evaluate()
                bar.set_postfix(
                    eval_objective=f"{scalars['eval/objective']:.5f}", best=f"{st.best_objective:.5f}"
                )
            if term or trunc:
                m = info["metrics"]
                st.episodes += 1
                self.logger.log(
                    st.steps,
                    {
                        "charts/episodic_return": ep_return,
                        "charts/episode_length": ep_len,
                        "charts/objective": m["objective"],
                        "charts/success": float(m["success"]),
                    },
                )
                ep_return, ep_len = 0.0, 0
                if st.steps >= st.next_checkpoint:
                    while st.next_checkpoint <= st.steps:
                        st.next_checkpoint += cfg.checkpoint_every
                    self.logger.flush()
                    self.save_checkpoint_hook(self.state_dict())
                obs, info = self._reset_env(first=False)
        bar.close()
        if st.next_eval - cfg.eval_every < st.steps:  # the final policy has not been evaluated yet
            self.evaluate()
        self.logger.flush()
        self.save_checkpoint_hook(self.state_dict())
        return st
