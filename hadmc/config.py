"""HaDMC's configuration: every hyperparameter of the paper's Table "Setup for model training".

Defaults are the paper's values; where the paper gives none (network widths, the decoder's
learning rate, the target-noise clip, the latent bounds) the choice is documented in
docs/hadmc.md. ``budget_config`` scales the lengths to a named leaderboard budget.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from baselines.common.budget import config_for_budget
from baselines.common.loop import check_learned_reward, check_rate_reference
from drone_charger_marl.errors import ConfigError

VARIANTS = ("full", "no_aae", "no_ml")
"""``full``: HaDMC; ``no_aae``: HaDMC-AAE (no AAE); ``no_ml``: HaDMC-ML (no mutual learning)."""

VARIANT_NAMES = {"full": "HaDMC", "no_aae": "HaDMC-AAE", "no_ml": "HaDMC-ML"}
"""Leaderboard name of each variant."""


TABLE_CODES = ("random", "binary", "circle")
"""The table's init (``HaDMCConfig.table_code``): the paper's N(0, 1) draws, or a code of the two
agents' choices (``hadmc.decoder.table_rows``)."""

RELABEL_MODES = ("", "inconsistent", "always")
"""What ``HaDMCConfig.relabel_latent`` may be: off, HyAR's rule, or every stored z."""

CANONICAL_KEYS = ("angle", "detour", "grd")
"""The charging points' rank orders ``HaDMCConfig.canonical_key`` may name (``hadmc.canonical``)."""


@dataclasses.dataclass(frozen=True)
class HaDMCConfig:
    """All of HaDMC's settings. Frozen; validated on construction."""

    variant: str = "full"
    """Which model: one of ``VARIANTS``."""
    kappa1: int = 6
    """Size of the latent discrete action z and of each embedding-table row."""
    kappa2: int = 14
    """Size of the latent continuous action x and of the AAE's code h (HaDMC-AAE uses 1: x is the time)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the actor trunk and of each critic (not given by the paper)."""
    decoder_hidden: tuple[int, ...] = (128, 128)
    """Hidden widths of the AAE's encoder, decoder and discriminator (not given by the paper)."""
    lr: float = 4e-5
    """Learning rate eta of actor and critics."""
    actor_lr: float = 0.0
    """Learner-side, not the paper's: the actor's own learning rate; 0 (the default) uses ``lr`` for
    the actor too, as the paper does."""
    gamma: float = 0.995
    """Discount ratio lambda."""
    tau: float = 5e-3
    """Soft-update coefficient delta of the target networks."""
    policy_delay: int = 30
    """Critic steps per actor step and target update."""
    batch_size: int = 256
    """Policy mini-batch b_mu (also the number of tuples collected before updates start)."""
    update_every: int = 1
    """Learner-side, not the paper's: one TD3 update (critic step) every this many env steps (SB3's
    ``train_freq``); 1, the paper's Algorithm 1, updates after every step. Larger trains faster in
    wall time with fewer updates for the same env-step budget."""
    buffer_size: int = 10_000
    """Capacity of the policy replay buffer R_mu."""
    exploration_noise: float = 0.1
    """Std sigma of the Gaussian noise on every element of z and x while acting."""
    target_noise: float = 0.4
    """Std sigma' of the target policy's smoothing noise."""
    target_noise_clip: float = 0.5
    """That noise is clipped to [-clip, clip] (the paper says "clipped", not to what: TD3's 0.5)."""
    pretrain_buffer_size: int = 100_000
    """Capacity of R_pi, filled by a uniform random policy over valid (a_dis, a_con)."""
    pretrain_steps: int = 200_000
    """Decoder pre-training steps n_pi."""
    pretrain_batch_size: int = 1024
    """Decoder mini-batch b_pi."""
    decoder_lr: float = 1e-3
    """Adam learning rate of table, encoder, decoder and discriminator (not given by the paper)."""
    alpha1: float = 0.5
    """Weight of the embedding term in the reconstruction loss L1."""
    alpha2: float = 0.5
    """Weight of the encoder-code term in the discriminator loss L2."""
    latent_percentile: float = 2.0
    """x in [-1, 1] is mapped onto [p, 100 - p] percentiles of the encoder's codes, per dimension."""
    total_steps: int = 8_000_000
    """Environment steps n_mu of policy training."""
    eval_every: int = 20_000
    """Evaluate on the held-out train deployments every this many steps."""
    eval_deployments: int = 20
    """The last this many train deployments are held out for evaluation (one greedy episode each)."""
    checkpoint_every: int = 20_000
    """Checkpoint between episodes after every this many steps."""
    reward: str = "paper"
    """Training reward of the env (``paper``: SPEC 5's four cases; ``sparse``)."""
    truncation_as_failure: bool = False
    """Learner-side, not the paper's: a time-limit truncation enters the TD3 targets as a failure
    (the env's own failure reward, xi3 (n - sum nu) with the paper's reward and 0 with the sparse
    one, is added to the last stage's reward and that transition does not bootstrap). The env's
    reward and metrics are unchanged. Off by default (the paper's learner); docs/hadmc.md, "Learner
    options", has the measurements."""
    mask_idle_rendezvous: bool = False
    """Learner-side, not the paper's: at decode time (training and the saved policy) also forbid
    charging at the charging point where the drone already is, which only repeats the charge just
    made (``hadmc.decoder.forbid_idle_rendezvous``). Off by default (the env's mask only)."""
    reward_scale: float = 1.0
    """Learner-side, not the paper's: the replay buffer stores the env's reward times this (the
    sparse reward u(E)/t(E) is about 1e-3; critic targets of order 1 need about 1e3). 1: unscaled."""
    progress_reward: float = 0.0
    """Learner-side, not the paper's: the replay buffer's reward also gets this times the fraction of
    the PoIs observed in the stage, after ``reward_scale`` (at most this much per episode; a dense
    progress signal for the sparse reward). 0: none."""
    potential_shaping: bool = False
    """Learner-side, not the paper's: add gamma Phi(s') - Phi(s) to the stored reward, Phi = u / t of
    the schedule so far and 0 at a terminal state (``baselines.common.loop.LoopConfig.
    potential_shaping``; potential-based, so the optimal policy is unchanged). Off by default."""
    rate_reference: str = ""
    """Learner-side, not the paper's: "" (off) or "GRD". The replay buffer stores Dinkelbach's stage
    reward instead of the env's: the utility the stage gained less lam times the time it took, lam
    = GRD's objective on the episode's deployment, so that an episode's return is u - lam t, positive
    exactly when its schedule beats GRD's there (``baselines.common.rate_reward``; a failure costs
    its utility and 3 more). ``reward_scale`` and ``progress_reward`` still apply; not with
    ``potential_shaping``. The policy never sees lam. Off by default."""
    n_step: int = 1
    """Learner-side, not the paper's: TD targets over n-step returns (``baselines.common.replay.
    NStepWriter``), which carry a sparse end-of-episode reward back n stages per update. 1: TD3's."""
    shield: bool = False
    """Learner-side, not the paper's: at decode time (training and the saved policy) forbid observing
    p_{i+1} when the drone could not reach a charging point afterwards, cap the observation time at
    the survivable one, and raise a charging time to the least one after which the drone can move on
    (``hadmc.shield``; lossless: no successful schedule loses a move). Off by default."""
    shield_memory: bool = False
    """Learner-side, not the paper's; needs ``shield``: the shield also remembers the charging
    points visited since the last observation and forbids charging there again (a round trip with
    no observation is never needed), raising a charge to the least that lets the drone observe on or
    reach a charging point not yet visited (``hadmc.shield.Visits``). Off by default."""
    defer_charging: bool = False
    """Learner-side, not the paper's; needs ``shield``: the drone may not go to charge while GRD's
    test passes, i.e. while it can observe p_{i+1} for tau_max and still reach a charging point
    (``hadmc.shield.Shield.refine``). Not lossless: a schedule that charges early, where the
    charger already stands, loses that move; GRD's and GRD-ED's schedules (0.69-0.75 and 0.88-0.94
    of the optimum) keep all of theirs. Off by default."""
    grd_charge_point: bool = False
    """Learner-side, not the paper's; needs ``defer_charging``: where the drone charges is GRD's
    choice, the charging point GRD's rules 2 and 3 pick in this state (``hadmc.features.
    DecisionFeatures.charge_point_now``), whenever the refined mask allows it; the other charge rows
    are forbidden. With ``defer_charging``, ``full_observation`` and ``full_charge`` as well, the
    drone's one choice left is to observe for less than tau_max where GRD would charge; HaDMC learns
    mostly where the charger goes while the drone observes, the part of the schedule GRD-ED gains
    on. Not lossless. Off by default (measured in docs/hadmc.md: worse than without it)."""
    full_observation: bool = False
    """Learner-side, not the paper's: every observation lasts tau_max (the top of the time range;
    the env clips it to p_{i+1}'s own tau_max, the shield to the survivable time), whatever the
    decoded a_con; charging times are still the decoder's. Why: observing p_i one time unit longer
    adds 1 / sum_j tau_max_j to u(E) and 1 to t(E), which raises u / t whenever u / t is below
    1 / sum_j tau_max_j, and every schedule's is (u <= sum_i tau_i / sum_j tau_max_j and t >
    sum_i tau_i); only the energy it costs (more charging, perhaps another stop) can make a shorter
    observation better. Not lossless. Off by default."""
    full_charge: bool = False
    """Learner-side, not the paper's: every charge fills the battery (the top of the time range;
    the env caps tau~ at a full battery), whatever the decoded a_con, as GRD and GRD-ED charge.
    Why: the energy a schedule needs is charged at gamma_c whatever the stops, so a partial charge
    saves no charging time overall but brings the next stop, with its detour and wait, sooner.
    Not lossless (a last stop need not fill up). With ``full_observation`` as well, the decoded
    a_con is never used: HaDMC then chooses only the joint discrete action. Off by default."""
    decision_features: bool = False
    """Learner-side, not the paper's: actor and critic also read travel energies and times computed
    from the observation (per charging point: flight to it and from it to the next target, the
    charger's travel to it; for the next target: flight to it, on to a charging point, GRD's spare
    energy test; ``hadmc.features``). Off by default (the raw observation only)."""
    freeze_table: bool = False
    """Learner-side, not the paper's: pre-training's L1 leaves the embedding table out, so its rows
    stay at their N(0, 1)-clipped init (the paper's L1 pulls some rows within ~0.01 of each other,
    below the exploration noise); the AAE is trained as before, its discriminator still conditioned
    on (a_emb, s). What ``experiments/frozen_table.py`` measured, as an option. Off by default."""
    table_code: str = "random"
    """Learner-side unless "random" (the paper's N(0, 1) rows): the table's rows start as a code of
    the two agents' discrete actions, the drone's a on one coordinate and the charger's c_k on others:
    "binary" (c_k's binary digits; needs kappa1 >= 1 + ceil(log2 m)) or "circle" (a point on a
    circle, in clockwise order; kappa1 >= 3; meant with ``canonical_order``).
    ``hadmc.decoder.table_rows``; with ``freeze_table`` they stay so."""
    canonical_order: bool = False
    """Learner-side, not the paper's; needs ``decision_features``, not with ``demonstrations``: the
    charging points are relabelled by their clockwise angle around the depot, read from the
    observation (``hadmc.canonical``): the networks see the observation and the features with the
    charging points in that order, and table row m a + k stands for the point of rank k. Off by
    default (the env's order, which says nothing about where a point is)."""
    canonical_key: str = "angle"
    """With ``canonical_order``, the order: "angle" (clockwise around the depot, the depot first; fixed
    over a deployment) or "detour" (per state, by the drone's flight from where it stands through the
    point to its next target, shortest first: rank 0 is the cheapest place to charge now) or "grd"
    ("detour" with the ``lookahead`` point, where GRD next charges, moved to rank 0; needs
    ``lookahead_features`` and ``shield``)."""
    anchor_start: bool = False
    """Learner-side, not the paper's; needs ``table_code`` "circle": the actor's z head starts with
    zero weights (and biases) on the charger's coordinates (1 onward), so the first policy picks rank
    0 in every state, the circle's centre; with ``canonical_key`` "grd" that is GRD-ED's charging
    point (the drone's coordinate 0 keeps its Kaiming init). Off by default."""
    demonstrations: str = ""
    """Learner-side, not the paper's: before policy training, this non-learned scheduler plays one
    episode on each training deployment through the decoder (``hadmc.demonstrations``); TD3 then
    samples ``demo_batch_size`` of those transitions beside each replay batch (critic on both,
    TD3+BC's cloning term in the actor's loss). Their stages count against ``total_steps``. "" (none)
    or ``GRD-ED``."""
    demo_labels: bool = False
    """Learner-side, not the paper's; needs ``demonstrations``: every state the agent explores is
    also labelled with the demonstrator's action there (it reads the training env's simulator) and
    kept (a ring of ``buffer_size``) for the cloning term only, as DAgger (Ross et al., 2011) does,
    so that cloning also covers the states the learner's own mistakes lead to. Off by default."""
    demo_batch_size: int = 64
    """Demonstrated transitions per TD3 update (with ``demonstrations``)."""
    bc_alpha: float = 2.5
    """TD3+BC's alpha (with ``demonstrations``): weight of the normalised Q term against the
    behaviour-cloning term (larger: less cloning; 0: cloning only, the critic does not move the actor)."""
    lookahead_features: bool = False
    """Learner-side, not the paper's; needs ``decision_features``: the features also say where the
    drone's energy next runs short if it observes on, each PoI for tau_max (the nearest charging
    point of the first PoI GRD's test fails at, one-hot, and how many PoIs until then;
    ``hadmc.features``): the point to send the charger ahead to. Off by default."""
    pretanh_penalty: float = 0.0
    """Learner-side, not the paper's: the actor's loss also gets this times mean(pre^2), pre = the
    actor's z and x before tanh (``baselines.common.td3.TD3Hyperparameters.pretanh_penalty``), so
    that the heads do not settle on tanh's flat tails, where the critic's gradient vanishes and a
    policy that learnt to stall cannot unlearn it. 0 (the paper's TD3 loss)."""
    random_action_prob: float = 0.0
    """Learner-side, not the paper's: while exploring, with this probability act with a uniformly
    drawn allowed joint action instead of the actor's (its table row tanh(q[a]) as z, plus the usual
    noise, and a uniform x; the stored latent is that one). 0 (the paper's Gaussian noise only)."""
    relabel_latent: str = ""
    """Learner-side, not the paper's: the z stored in the replay for the critic. The masks (the env's
    and the options') make the executed row the nearest *allowed* one, which need not be z's nearest
    row, so Q(s, z, x) would have to learn the mask. ``"inconsistent"``: z is replaced by the executed
    row's code tanh(q[k]) when its nearest row (over all rows) is not k (HyAR's representation-shift
    rule; the table does not change during RL, so this is exact at store time); ``"always"``: every
    stored z is the executed row's code (the critic sees the action taken, as in Wolpertinger).
    "" (the paper's: the actor's noisy z)."""
    row_features: bool = False
    """Learner-side, not the paper's; needs ``decision_features`` and ``freeze_table``: the critic also
    reads the per-point decision features of the row that z stands for, gathered softly:
    sum_i w_i(z) f_i with w = softmax(-||z - tanh(q_i)||^2 / ``row_temperature``) over the 2m rows,
    f_i = (row i's charging point's four per-point features, its ``lookahead`` flag, row i's a).
    Why: an MLP on [features(s), z] must itself learn which point's features z points at, the
    indexing an MLP does badly; this hands them over, differentiable in z, so dQ/dz can say "that
    point is nearer". ``hadmc.networks.RowFeatureTwinCritic``. Off by default."""
    row_temperature: float = 0.02
    """``row_features``' softmax temperature, in squared z distance (> 0). The circle code's
    neighbouring rows are 0.1 (m = 16) to 1.7 (m = 4) apart squared, so at a row's code its weight
    is nearly 1, and halfway between two rows it is 1/2 each."""
    select_by_critic: bool = False
    """Learner-side, not the paper's: acting greedily (the held-out evaluations, the policy files, the
    leaderboard), a_dis is the allowed table row with the highest Q1(s, [tanh(q_i), x]) (x: the
    actor's) instead of the allowed row nearest the actor's z: Wolpertinger's selection (Dulac-Arnold
    et al. 2015) over all 2m rows. Exploring is unchanged, so training is too; only the policy that
    is scored and kept differs, and the policy file also holds the critic. Why: with
    ``row_features`` the critic ranks the rows better than the actor follows it
    (``experiments/critic_selection.py``). Off by default."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ConfigError(f"variant ({self.variant!r}) must be one of {VARIANTS}.")
        positive_ints = (
            "kappa1",
            "kappa2",
            "policy_delay",
            "batch_size",
            "update_every",
            "buffer_size",
            "pretrain_buffer_size",
            "pretrain_batch_size",
            "total_steps",
            "eval_every",
            "eval_deployments",
            "checkpoint_every",
            "n_step",
            "demo_batch_size",
        )
        for name in positive_ints:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} ({value!r}) must be a positive integer.")
        if (
            isinstance(self.pretrain_steps, bool)
            or not isinstance(self.pretrain_steps, int)
            or self.pretrain_steps < 0
        ):
            raise ConfigError(f"pretrain_steps ({self.pretrain_steps!r}) must be an integer >= 0.")
        for name in ("hidden", "decoder_hidden"):
            value = getattr(self, name)
            if (
                not isinstance(value, tuple)
                or not value
                or not all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in value)
            ):
                raise ConfigError(f"{name} ({value!r}) must be a non-empty tuple of positive integers.")
        for name in ("lr", "decoder_lr", "tau"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be in (0, 1].")
        if not 0 <= self.actor_lr <= 1:
            raise ConfigError(f"actor_lr ({self.actor_lr!r}) must be in [0, 1] (0: lr's value).")
        if not 0 < self.gamma <= 1:
            raise ConfigError(f"gamma ({self.gamma!r}) must be in (0, 1].")
        for name in ("alpha1", "alpha2"):
            if not 0 < getattr(self, name) < 1:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be in (0, 1) (the paper's range).")
        for name in ("exploration_noise", "target_noise", "target_noise_clip", "bc_alpha", "pretanh_penalty"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be >= 0.")
        if not 0 <= self.latent_percentile < 50:
            raise ConfigError(f"latent_percentile ({self.latent_percentile!r}) must be in [0, 50).")
        for field in dataclasses.fields(self):
            if field.type == "bool" and not isinstance(getattr(self, field.name), bool):
                raise ConfigError(f"{field.name} ({getattr(self, field.name)!r}) must be a bool.")
        p = self.random_action_prob
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
            raise ConfigError(f"random_action_prob ({self.random_action_prob!r}) must be in [0, 1].")
        check_learned_reward(self.reward_scale, self.progress_reward)
        check_rate_reference(self.rate_reference, self.potential_shaping)
        if self.shield_memory and not self.shield:
            raise ConfigError("shield_memory (True) needs shield (False); set shield=True as well.")
        if self.defer_charging and not self.shield:
            raise ConfigError("defer_charging (True) needs shield (False); set shield=True as well.")
        if self.grd_charge_point and not self.defer_charging:
            raise ConfigError(
                "grd_charge_point (True) needs defer_charging (False); set defer_charging=True as well."
            )
        if self.demonstrations not in ("", "GRD-ED"):  # hadmc.demonstrations.DEMONSTRATORS
            raise ConfigError(f"demonstrations ({self.demonstrations!r}) must be '' (none) or 'GRD-ED'.")
        if self.lookahead_features and not self.decision_features:
            raise ConfigError(
                "lookahead_features (True) needs decision_features (False); set decision_features=True as well."
            )
        if self.table_code not in TABLE_CODES:
            raise ConfigError(f"table_code ({self.table_code!r}) must be one of {TABLE_CODES}.")
        if self.canonical_order and not self.decision_features:
            raise ConfigError(
                "canonical_order (True) needs decision_features (False); set decision_features=True as well."
            )
        if self.canonical_key not in CANONICAL_KEYS:
            raise ConfigError(f"canonical_key ({self.canonical_key!r}) must be one of {CANONICAL_KEYS}.")
        if self.anchor_start and self.table_code != "circle":
            raise ConfigError(
                f"anchor_start (True) needs table_code 'circle' ({self.table_code!r}); set table_code='circle' as well."
            )
        if self.canonical_key == "grd" and not self.shield:
            raise ConfigError("canonical_key ('grd') needs shield (False); set shield=True as well.")
        if self.canonical_key == "grd" and not self.lookahead_features:
            raise ConfigError(
                "canonical_key ('grd') needs lookahead_features (False); set lookahead_features=True as well."
            )
        if self.canonical_key != "angle" and not self.canonical_order:
            raise ConfigError(
                f"canonical_key ({self.canonical_key!r}) needs canonical_order (False); set canonical_order=True as well."
            )
        if self.canonical_order and self.demonstrations:
            raise ConfigError(
                f"canonical_order (True) cannot be combined with demonstrations ({self.demonstrations!r})."
            )
        if self.demo_labels and not self.demonstrations:
            raise ConfigError(
                "demo_labels (True) needs demonstrations (''); set demonstrations='GRD-ED' as well."
            )
        if self.relabel_latent not in RELABEL_MODES:
            raise ConfigError(f"relabel_latent ({self.relabel_latent!r}) must be one of {RELABEL_MODES}.")
        if self.row_features and not (self.decision_features and self.freeze_table):
            raise ConfigError(
                f"row_features (True) needs decision_features ({self.decision_features!r}) and freeze_table "
                f"({self.freeze_table!r}); set both True as well."
            )
        t = self.row_temperature
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0:
            raise ConfigError(f"row_temperature ({self.row_temperature!r}) must be > 0.")
        if self.reward not in ("paper", "sparse"):
            raise ConfigError(f"reward ({self.reward!r}) must be 'paper' or 'sparse'.")

    @property
    def uses_aae(self) -> bool:
        """HaDMC-AAE has no AAE: x is read as the time directly."""
        return self.variant != "no_aae"

    @property
    def mutual_learning(self) -> bool:
        """Only full HaDMC lets L1 train the table and conditions the discriminator on (a_emb, s)."""
        return self.variant == "full"

    @property
    def x_dim(self) -> int:
        """Size of the actor's x head."""
        return self.kappa2 if self.uses_aae else 1

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HaDMCConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"unknown HaDMC config fields {sorted(unknown)}; known: {sorted(known)}.")
        values = dict(data)
        for name in ("hidden", "decoder_hidden"):
            if name in values:
                values[name] = tuple(values[name])
        return cls(**values)


BUDGET_LENGTHS: dict[str, dict[str, Any]] = {
    # smoke checks the pipeline end to end in seconds, so it also shrinks the networks and the batch
    "smoke": {
        "hidden": (64, 64),
        "decoder_hidden": (32, 32),
        "batch_size": 64,
        "pretrain_buffer_size": 2_000,
        "pretrain_steps": 20,
        "pretrain_batch_size": 256,
        "eval_every": 500,
        "checkpoint_every": 200,
        "eval_deployments": 3,
    },
    # cpu: 40k env steps are too few for the paper's lr 4e-5 / actor every 30 critic steps (the actor
    # gets ~1,300 updates and learns to stall); docs/hadmc.md "The cpu preset" gives the measurements.
    "cpu": {
        "pretrain_buffer_size": 20_000,
        "pretrain_steps": 2_000,
        "eval_every": 5_000,
        "checkpoint_every": 5_000,
        "lr": 3e-4,
        "policy_delay": 2,
        "truncation_as_failure": True,
        "mask_idle_rendezvous": True,
        "random_action_prob": 0.2,
    },
    "paper": {},
}
"""HaDMC-specific settings per leaderboard budget (the env-step count comes from the budget itself)."""

CPU_RECIPE: dict[str, Any] = {
    # a shield that forbids only hopeless moves, and the objective u(E)/t(E) as the reward, scored
    # stage by stage against GRD's rate (Dinkelbach)
    "shield": True,
    "shield_memory": True,
    "reward": "sparse",
    "reward_scale": 10,
    "progress_reward": 0,
    "rate_reference": "GRD",
    "gamma": 0.999,
    # the critic reads per-charging-point features, and a frozen circle code names the points in order
    "decision_features": True,
    "lookahead_features": True,
    "freeze_table": True,
    "canonical_order": True,
    "table_code": "circle",
    "row_features": True,
    # the drone's route as GRD's: charge only when GRD's test fails, observe fully, charge fully
    "defer_charging": True,
    "full_observation": True,
    "full_charge": True,
    # a slower actor, and greedy acting by the critic's best allowed row
    "actor_lr": 1e-4,
    "select_by_critic": True,
    # one update every second env step, on 128-wide networks: the 10-minute target on 40 PoIs
    "update_every": 2,
    "hidden": (128, 128),
}
"""HaDMC's learner recipe at the ``cpu`` budget, on top of ``BUDGET_LENGTHS["cpu"]``: with it HaDMC
beats GRD at 40k env steps, and a 40-PoI run trains in under 10 minutes on 2 cores (docs/hadmc.md,
"Budgets"). HaDMC only: its AAE and the table's mutual learning act on nothing under it
(full_observation + full_charge fix a_con, freeze_table the table), so the two ablations keep the
plain ``cpu`` preset, where what they remove matters."""

VARIANT_RECIPES: dict[tuple[str, str], dict[str, Any]] = {("cpu", "full"): CPU_RECIPE}
"""(budget, variant) -> learner settings on top of the budget's, which ``overrides`` may replace."""


def budget_config(
    budget: str, env_steps: int, variant: str = "full", *, recipe: bool = True, **overrides: Any
) -> HaDMCConfig:
    """The config for a named budget of ``env_steps`` policy steps, with ``overrides`` on top.
    ``recipe=False`` leaves out ``VARIANT_RECIPES`` (the plain preset, for studies made on it)."""
    if budget not in BUDGET_LENGTHS:
        raise ConfigError(f"budget ({budget!r}) has no HaDMC lengths; known: {sorted(BUDGET_LENGTHS)}.")
    arguments = {"variant": ("variant", variant), "total_steps": ("env_steps", env_steps)}
    extra = VARIANT_RECIPES.get((budget, variant), {}) if recipe else {}
    lengths = {**BUDGET_LENGTHS[budget], **extra}
    return config_for_budget(HaDMCConfig, arguments, lengths, overrides)
