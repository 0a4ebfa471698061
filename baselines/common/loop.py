"""The off-policy training loop: act, store, update, evaluate, checkpoint.

**Collection.** With ``num_envs = 1`` (the default) the agent acts in one ``JointEnv``, one env
step a loop step. With ``num_envs = N > 1`` it acts in a ``JointVectorEnv`` of N envs on the same
deployments, reward and observation options (env ``i`` seeded ``seed + i``): one batched
``explore_batch`` and one ``step`` a loop step, N env steps; an env whose episode ended is reset
at once (``reset_mask``: SAME_STEP, so no step is spent on the vector env's NEXT_STEP autoreset).

**Update-to-data** (SB3's ``train_freq`` / ``gradient_steps``, in its ``"step"`` unit): after
every ``train_freq``-th loop step, once the replay holds ``learning_starts`` transitions, the agent
takes ``gradient_steps`` updates. That is ``gradient_steps / (train_freq * num_envs)`` updates per
env step; the defaults (1, 1, 1) are one update after every env step, the paper's.

**Budget.** The loop stops at exactly ``total_steps`` env steps (``prior_steps`` included): when
fewer than N remain, the last loop step is taken by the first r < N envs only (a
``JointVectorEnv`` of r envs loaded with their state; that step is the run's last).

**Checkpoints.** With one env they are taken only between episodes (the first episode end after
every ``checkpoint_every`` steps), so the env needs no mid-episode snapshot: the run's whole
state is the agent, the replay buffer, the generators, the env's deployment-drawing RNG and the
counters below. With the vector env they are taken at the first loop step after every
``checkpoint_every`` steps, with the vector env's whole state (``JointVectorEnv.state_dict``:
episodes in progress and deployment draws included) and the running episode sums. Either way
a resumed run repeats the uninterrupted one exactly (on CPU), and a kill loses at most the steps
since the last checkpoint. ``run_payload`` is what such a checkpoint holds and ``resume_loop``
rebuilds the loop from it, for every learner on this loop (HaDMC, HyAR).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import torch
from tqdm.auto import tqdm

from baselines.common import validate
from baselines.common.evaluation import evaluate_objective
from baselines.common.logger import RunLogger
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import Generators, numpy_state, set_numpy_state
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.vector import JointVectorEnv


class OffPolicyAgent(Protocol):
    """What the loop needs from an algorithm (``explore_batch`` only when ``num_envs > 1``)."""

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        """(env action, the action vector to store in the replay buffer), with exploration noise."""
        ...

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        """The deterministic env action used for evaluation."""
        ...

    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        """One gradient step; losses keyed under ``losses/``."""
        ...


class VectorAgent(OffPolicyAgent, Protocol):
    """An agent that can act in N envs at once (the loop's ``num_envs > 1``)."""

    def explore_batch(
        self, obs: np.ndarray, masks: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """``explore`` for (N, obs_dim) observations and (N, 2m) masks: ((N,) joint actions,
        (N, 1) times) and the (N, action_dim) rows to store."""
        ...


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Lengths and periods of the loop, in environment steps (stages) unless a field says otherwise."""

    total_steps: int
    """Environment steps of training (summed over the envs; ``prior_steps`` included)."""
    learning_starts: int
    """Updates start once the replay buffer holds this many transitions."""
    eval_every: int
    """Evaluate the greedy policy on the held-out deployments every this many steps (and at the end)."""
    checkpoint_every: int
    """Checkpoint after every this many steps (one env: at the next episode end) and at the end."""
    log_every: int = 1000
    """Write loss and speed scalars every this many steps."""
    train_freq: int = 1
    """An update round after every this many loop steps, i.e. every ``train_freq * num_envs`` env
    steps (SB3's ``train_freq`` in steps of the (vector) env)."""
    gradient_steps: int = 1
    """Agent updates in each round (SB3's ``gradient_steps``)."""
    num_envs: int = 1
    """Envs acted in at once: 1 is one ``JointEnv``; N > 1 a ``JointVectorEnv`` of N envs."""
    prior_steps: int = 0
    """Env steps the run already took before this loop (HaDMC's random pre-training collection):
    the step counter starts there, so that the budget ``total_steps`` counts them too."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            validate.int_at_least(
                field.name, getattr(self, field.name), 0 if field.name == "prior_steps" else 1
            )
        if self.prior_steps >= self.total_steps:
            raise ConfigError(
                f"prior_steps ({self.prior_steps}) must be below total_steps ({self.total_steps}): "
                "the budget must leave env steps for training."
            )

    @property
    def updates_per_env_step(self) -> float:
        """The update-to-data ratio: ``gradient_steps / (train_freq * num_envs)``."""
        return self.gradient_steps / (self.train_freq * self.num_envs)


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
        env: the joint view over the training deployments (with ``cfg.num_envs > 1`` the loop
            steps a ``JointVectorEnv`` on its deployments and reward instead).
        agent: the algorithm (with ``explore_batch`` when ``cfg.num_envs > 1``).
        replay: its replay buffer.
        cfg: lengths, periods and the update-to-data setting.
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
        start = cfg.prior_steps
        self.state = LoopState(
            steps=start, next_eval=start + cfg.eval_every, next_checkpoint=start + cfg.checkpoint_every
        )
        self._env_rng_state: str | None = None
        self._started = False
        self._losses: dict[str, float] = {}
        self._last_eval_step: int | None = None
        self.venv: JointVectorEnv | None = None
        if cfg.num_envs > replay.capacity:
            raise ConfigError(
                f"num_envs ({cfg.num_envs}) must be at most the replay's capacity ({replay.capacity}): "
                "one step of the vector env stores num_envs transitions."
            )
        if cfg.num_envs > 1:
            if not callable(getattr(agent, "explore_batch", None)):
                raise ConfigError(
                    f"num_envs ({cfg.num_envs}) > 1 needs an agent with explore_batch; "
                    f"{type(agent).__name__} has none (use num_envs=1)."
                )
            self.venv = JointVectorEnv(
                num_envs=cfg.num_envs,
                deployments=env.parallel.deployments,
                reward_config=env.parallel.reward_config,
                observation=env.parallel.observation,
            )
        self._vector_saved: dict[str, Any] | None = None
        self._ep_return = np.zeros(cfg.num_envs)
        self._ep_length = np.zeros(cfg.num_envs, dtype=np.int64)

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {"counters": self.state.state_dict()}
        if self.venv is None:
            # before the first reset the env's RNG is not the loop's yet (a pre-training phase may
            # have drawn from it): a run resumed from there seeds it afresh, as the uninterrupted run does
            state["env_rng"] = numpy_state(self.env.parallel.np_random) if self._started else None
        else:
            state["vector"] = (
                {
                    "env": tensors_of(self.venv.state_dict()),
                    "ep_return": torch.from_numpy(self._ep_return.copy()),
                    "ep_length": torch.from_numpy(self._ep_length.copy()),
                }
                if self._started
                else None
            )
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.state = LoopState(**state["counters"])
        if self.venv is None:
            self._env_rng_state = state.get("env_rng")
        else:
            self._vector_saved = state.get("vector")

    # ------------------------------------------------------------------------------ pieces
    def _reset_env(self, first: bool) -> tuple[np.ndarray, dict[str, Any]]:
        self._started = True
        if first:
            obs, info = self.env.reset(seed=self.seed)
            if self._env_rng_state is None:
                return obs, info
            set_numpy_state(self.env.parallel.np_random, self._env_rng_state)
        return self.env.reset()

    def evaluate(self) -> dict[str, float]:
        scalars = evaluate_objective(self.agent.greedy, self.eval_deployments)
        self.logger.log(self.state.steps, scalars)
        self._last_eval_step = self.state.steps
        if scalars["eval/objective"] > self.state.best_objective:
            self.state.best_objective = scalars["eval/objective"]
            self.on_new_best(scalars)
        return scalars

    def _after_step(self, before: int, bar: Any, t0: float, s0: int) -> None:
        """Updates, loss/speed logs and evaluation, after a loop step that took the run from
        ``before`` env steps to ``self.state.steps``."""
        st, cfg = self.state, self.cfg
        loop_steps = -(-(st.steps - cfg.prior_steps) // cfg.num_envs)  # the last one may be partial
        if loop_steps % cfg.train_freq == 0 and len(self.replay) >= cfg.learning_starts:
            for _ in range(cfg.gradient_steps):
                self._losses = self.agent.update(self.replay)
                st.updates += 1
        if st.steps // cfg.log_every > before // cfg.log_every:
            speed = (st.steps - s0) / max(time.perf_counter() - t0, 1e-9)
            self.logger.log(st.steps, {**self._losses, "charts/steps_per_second": speed})
        if st.steps >= st.next_eval:
            while st.next_eval <= st.steps:
                st.next_eval += cfg.eval_every
            scalars = self.evaluate()
            bar.set_postfix(
                eval_objective=f"{scalars['eval/objective']:.5f}", best=f"{st.best_objective:.5f}"
            )

    def _checkpoint_if_due(self) -> None:
        st = self.state
        if st.steps >= st.next_checkpoint:
            while st.next_checkpoint <= st.steps:
                st.next_checkpoint += self.cfg.checkpoint_every
            self.logger.flush()
            self.save_checkpoint_hook(self.state_dict())

    def _finish(self, bar: Any) -> LoopState:
        bar.close()
        if self._last_eval_step != self.state.steps:  # the final policy has not been evaluated yet
            self.evaluate()
        self.logger.flush()
        self.save_checkpoint_hook(self.state_dict())
        return self.state

    # ------------------------------------------------------------------------------ runs
    def run(self, progress: bool = True) -> LoopState:
        """Train to ``total_steps``; the final counters."""
        st, cfg = self.state, self.cfg
        bar = tqdm(total=cfg.total_steps, initial=st.steps, disable=not progress, unit="step", smoothing=0.1)
        if self.venv is not None:
            self._run_vector(self.venv, bar)
            return self._finish(bar)
        obs, info = self._reset_env(first=True)
        ep_return, ep_len = 0.0, 0
        t0, s0 = time.perf_counter(), st.steps
        while st.steps < cfg.total_steps:
            env_action, stored = self.agent.explore(obs, info["action_mask"])
            next_obs, reward, term, trunc, info = self.env.step(env_action)
            # done is a true termination only: a time-limit truncation still bootstraps
            self.replay.add(obs, stored, reward, next_obs, term)
            obs = next_obs
            st.steps += 1
            ep_return += reward
            ep_len += 1
            bar.update(1)
            self._after_step(st.steps - 1, bar, t0, s0)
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
                self._checkpoint_if_due()
                obs, info = self._reset_env(first=False)
        return self._finish(bar)

    def _run_vector(self, venv: JointVectorEnv, bar: Any) -> None:
        st, cfg = self.state, self.cfg
        n = cfg.num_envs
        if self._vector_saved is None:
            venv.reset(seed=self.seed)
        else:
            venv.load_state_dict(arrays_of(self._vector_saved["env"]))
            self._ep_return = self._vector_saved["ep_return"].numpy().copy()
            self._ep_length = self._vector_saved["ep_length"].numpy().copy()
        self._started = True
        obs, masks = venv.observations, venv.action_masks()
        t0, s0 = time.perf_counter(), st.steps
        while st.steps < cfg.total_steps:
            width = min(n, cfg.total_steps - st.steps)
            (a_dis, times), stored = self.agent.explore_batch(obs, masks)
            env = venv
            if width < n:  # the budget's last step: only the first `width` envs take it
                env = JointVectorEnv(
                    num_envs=width,
                    deployments=venv.deployments,
                    reward_config=venv.reward_config,
                    observation=venv.observation,
                )
                env.load_state_dict(venv.state_dict(range(width)))
            next_obs, reward, term, trunc, info = env.step((a_dis[:width], times[:width]))
            # done is a true termination only: a time-limit truncation still bootstraps
            self.replay.add_batch(obs[:width], stored[:width], reward, next_obs, term)
            ended = term | trunc
            ret, length = self._ep_return[:width], self._ep_length[:width]
            ret += reward
            length += 1
            episodes: dict[str, float] | None = None
            if ended.any():
                m = info["metrics"]
                episodes = {  # means over the episodes that ended in this step (one row per step)
                    "charts/episodic_return": float(ret[ended].mean()),
                    "charts/episode_length": float(length[ended].mean()),
                    "charts/objective": float(np.mean(m["objective"][ended])),
                    "charts/success": float(np.mean(m["success"][ended])),
                }
                st.episodes += int(ended.sum())
                ret[ended] = 0.0
                length[ended] = 0
                env.reset(options={"reset_mask": ended})
            if width == n:
                obs, masks = venv.observations, venv.action_masks()
            before = st.steps
            st.steps += width
            bar.update(width)
            self._after_step(before, bar, t0, s0)
            if episodes is not None:
                self.logger.log(st.steps, episodes)
            if st.steps < cfg.total_steps:  # the end's checkpoint is _finish's
                self._checkpoint_if_due()


def tensors_of(x: Any) -> Any:
    """numpy arrays -> tensors, recursively (checkpoints hold tensors and plain values only): what a
    checkpoint stores of ``JointVectorEnv.state_dict()``."""
    if isinstance(x, np.ndarray):
        return torch.from_numpy(x.copy())
    if isinstance(x, dict):
        return {k: tensors_of(v) for k, v in x.items()}
    return x


def arrays_of(x: Any) -> Any:
    """``tensors_of`` undone."""
    if isinstance(x, torch.Tensor):
        return x.numpy().copy()
    if isinstance(x, dict):
        return {k: arrays_of(v) for k, v in x.items()}
    return x


def run_payload(
    scenario: str,
    seed: int,
    cfg: Any,
    agent: Any,
    replay: ReplayBuffer,
    gens: Generators,
    loop: dict[str, Any],
) -> dict[str, Any]:
    """What an off-policy run's ``checkpoint.pt`` holds (HaDMC, HyAR): the run's identity and config,
    the agent, the replay buffer, the generators and ``OffPolicyLoop.state_dict()``."""
    return {
        "scenario": scenario,
        "seed": seed,
        "config": cfg.to_dict(),
        "agent": agent.state_dict(),
        "replay": replay.state_dict(),
        "generators": gens.state_dict(),
        "loop": loop,
    }


def resume_loop(
    saved: dict[str, Any],
    agent: Any,
    replay: ReplayBuffer,
    gens: Generators,
    out: Any,
    make_loop: Callable[[RunLogger], OffPolicyLoop],
) -> OffPolicyLoop:
    """The loop of a ``run_payload`` checkpoint: agent, replay and generators loaded, a logger that
    drops the rows logged after the checkpoint, and the loop's counters and env state restored."""
    agent.load_state_dict(saved["agent"])
    replay.load_state_dict(saved["replay"])
    gens.load_state_dict(saved["generators"])
    loop = make_loop(RunLogger(out, resume_step=int(saved["loop"]["counters"]["steps"])))
    loop.load_state_dict(saved["loop"])
    return loop
