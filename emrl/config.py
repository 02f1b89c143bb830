"""One config per run: every value of the on-line EM actor-critic, checked in one place.

A run's config comes from a preset (`emrl/presets.py`) and `--set KEY=VALUE` overrides; the
values' sources and measurements are in docs/decisions/. Time is in control steps of 0.01 s.
"""

from __future__ import annotations

import dataclasses
import json

from emrl.ngnet import NGnetConfig

ACTORS = ("softmax", "gradient")
CRITICS = ("q", "v_model", "value_gradient")
ACTOR_FITS = ("importance", "quadrature")
ACTOR_UPDATES = ("online", "batch")
DETERMINISTIC = ("mean", "critic")
TRAIN_INITS = ("default", "upright", "bottom", "uniform", "mixed")
NETS = ("critic_net", "model_net", "actor_net")


@dataclasses.dataclass(frozen=True)
class NetConfig:
    """The values of one of the agent's NGnets that differ between its nets."""

    init_width: float | tuple[float, ...]
    """std of a new unit in each scaled input (one value, or one per input)"""
    init_variance: float
    """output variance sigma^2 of a new unit"""
    prior_samples: float
    """a new unit's prior, in samples"""
    max_discount: float
    """cap on the discount lambda(t) of (7); 1 lets lambda(t) tend to 1 as in the paper"""
    ridge: float
    """relative ridge on each unit's covariance"""
    min_variance: float
    """floor of each unit's output variance"""


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    """The constants of the actor-critic (Sec. III) for one task."""

    domain: str
    """the suite's domain, e.g. pendulum"""
    task: str
    """the domain's task, e.g. swingup"""
    actor: str
    """"softmax": the paper's stochastic actor (III-C); "gradient": the previous method"""
    critic: str
    """what learns Q: "q" (one NGnet, (13)), "v_model" (V and a model) or "value_gradient\""""
    train_init: str
    """training starts: the task's default, or (pendulum) upright, bottom, uniform, mixed"""
    gamma: float
    """discount per control step"""
    temperature: float
    """T of the soft-max policy (14), in Q units"""
    hold: int
    """control steps each sampled action is held; 1 is the paper's"""
    trace_lambda: float
    """lambda of the replay's lambda-return targets; 0 gives (13)"""
    replay_sweeps: int
    """critic passes over the saved episode between episodes"""
    value_replay: int
    """v_model: passes of V over the buffer toward R + gamma^k V(x')"""
    online_critic: bool
    """the critic learns at every decision step (III-D 1-3)"""
    replay_batch: int
    """samples per M-step of the critic's replay; 1 is step-wise"""
    buffer_size: int
    """decision transitions the critic keeps across episodes"""
    mirror: bool
    """NGnet critics: each episode is replayed and kept reflected through the upright too"""
    model_samples: int
    """v_model: the model's samples an episode, in as many passes over the buffer as cover them"""
    model_batch: int
    """v_model: samples per M-step of the model's passes"""
    model_action_width: float
    """v_model: width in scaled u of the model's new units; 0 takes model_net.init_width"""
    actor_fit: str
    """"importance": the weights (20b) at the taken actions; "quadrature": (18) on a grid of u"""
    quadrature_points: int
    """values of u per state on the quadrature grid"""
    actor_replay: int
    """> 0: the actor is fitted at the buffer's last this many states; 0: at the episode's"""
    actor_states: int
    """> 0: a random subsample of that many of those states, each weighted to stand for the rest"""
    max_log_weight: float
    """clip of the log-weights (20b) above their mean"""
    actor_update: str
    """"online": the modified on-line EM (22); "batch": weighted batch EM on the same samples"""
    actor_iterations: int
    """batch EM iterations of each actor fit"""
    actor_anchor: float
    """pseudo-samples of each actor unit's old parameters in a batch fit"""
    actor_memory: float
    """fraction of each actor unit's old sums kept in a batch fit"""
    initial_exploration: float
    """std of the first actor's u, N m"""
    actor_grid: int
    """> 0: the actor starts as this many units per state dimension; 0: one unit"""
    deterministic: str
    """Omega(x): "mean", E[u|x]; "critic": the output of best Q among the top units'"""
    late_candidates: int
    """with deterministic=critic, > 0: the units Omega compares after late_ridge_episode episodes"""
    gradient_step: float
    """previous method: the actor's target is u + gradient_step dQ/du"""
    gradient_noise: float
    """previous method: std of the exploration noise, N m"""
    state_scale: tuple[float, ...]
    """each observation is divided by this before it enters a net"""
    periodic_inputs: bool
    """angles enter the nets as (cos, sin), so that hanging is one place"""
    fall_angle: float
    """> 0: a training trajectory ends, terminal, once an angle leaves +-fall_angle rad"""
    restarts: bool
    """with fall_angle: a fall is followed by a fresh start until the episode's time limit"""
    late_ridge: float
    """> 0: critic_net's ridge becomes this after late_ridge_episode episodes"""
    late_ridge_episode: int
    """learning episodes before late_ridge and late_candidates apply"""
    value_gradient_near: float
    """value_gradient: its DHP states are the buffer's within this scaled norm of the upright"""
    produce_distance: float
    """every net: a unit is produced at a sample farther than this (Mahalanobis) from all"""
    delete_count: float
    """every net: a unit holding fewer effective samples than this is deleted; 0: never"""
    max_units: int
    """every net: at most this many units"""
    discount_a: float
    """every net: a of the schedule lambda(t) = 1 - (1 - a) / (a t + 1)"""
    critic_net: NetConfig
    """Q, or V in v_model"""
    model_net: NetConfig
    """v_model: (x, u) -> (x' - x, R) of a held action"""
    actor_net: NetConfig
    """the actor's NGnet on the state"""

    def __post_init__(self):
        choices = {"actor": ACTORS, "critic": CRITICS, "actor_fit": ACTOR_FITS,
                   "actor_update": ACTOR_UPDATES, "train_init": TRAIN_INITS,
                   "deterministic": DETERMINISTIC}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}; "
                                 f"got {getattr(self, name)!r}")
        rules = [
            (self.train_init == "default" or self.domain == "pendulum",
             "train_init other than default is for the pendulum"),
            (self.critic != "value_gradient" or self.domain == "acrobot",
             "critic value_gradient is for the acrobot (its V is fitted about the upright)"),
            (self.critic != "value_gradient" or (not self.online_critic and self.actor_replay),
             "critic value_gradient needs online_critic=false and actor_replay > 0"),
            (not self.restarts or self.fall_angle, "restarts needs fall_angle > 0"),
            (self.deterministic == "mean" or self.actor == "softmax",
             "deterministic other than mean is for the soft-max actor (the gradient actor's "
             "is its mean)"),
            (not (self.late_candidates and self.critic == "value_gradient"),
             "late_candidates is for the NGnet critics (they count episodes)"),
            (not (self.late_ridge and self.critic == "value_gradient"),
             "late_ridge is for the NGnet critics"),
            (not (self.mirror and self.critic == "value_gradient"),
             "mirror is for the NGnet critics"),
            (not (self.actor_replay and self.actor == "softmax"
                  and self.actor_fit == "importance"),
             "actor_replay needs actor_fit=quadrature (the buffer keeps no behaviour densities)"),
        ]
        for ok, message in rules:
            if not ok:
                raise ValueError(message)
        counts = ("hold", "quadrature_points", "actor_iterations", "replay_batch",
                  "buffer_size", "model_samples", "model_batch", "max_units")
        sizes = ("replay_sweeps", "value_replay", "actor_replay", "actor_states", "actor_grid",
                 "late_candidates", "late_ridge_episode")
        positive = ("temperature", "max_log_weight", "initial_exploration", "gradient_step",
                    "gradient_noise", "value_gradient_near", "produce_distance")
        checks = {name: isinstance(getattr(self, name), int) and getattr(self, name) >= 1
                  for name in counts}
        checks.update({name: isinstance(getattr(self, name), int) and getattr(self, name) >= 0
                       for name in sizes})
        checks.update({name: getattr(self, name) > 0 for name in positive})
        checks.update({
            "gamma": 0 < self.gamma < 1, "trace_lambda": 0 <= self.trace_lambda <= 1,
            "actor_memory": 0 <= self.actor_memory < 1, "actor_anchor": self.actor_anchor >= 0,
            "model_action_width": self.model_action_width >= 0,
            "fall_angle": self.fall_angle >= 0, "late_ridge": self.late_ridge >= 0,
            "delete_count": self.delete_count >= 0, "discount_a": 0 < self.discount_a < 1,
            "state_scale": len(self.state_scale) > 0 and all(s > 0 for s in self.state_scale),
        })
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name} is out of range: {getattr(self, name)!r}")
        for name in NETS:
            self.ngnet(name)  # raises naming a value out of range

    def ngnet(self, name: str, init_width=None) -> NGnetConfig:
        """The NGnetConfig of net `name` (one of NETS), its new units `init_width` if given."""
        net = getattr(self, name)
        try:
            return NGnetConfig(
                init_width=net.init_width if init_width is None else init_width,
                init_variance=net.init_variance, prior_samples=net.prior_samples,
                produce_distance=self.produce_distance, delete_count=self.delete_count,
                max_units=self.max_units, discount_a=self.discount_a,
                max_discount=net.max_discount, ridge=net.ridge, min_variance=net.min_variance)
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None

    def to_dict(self) -> dict:
        """The config as JSON-able values (the nets as dicts)."""
        values = dataclasses.asdict(self)
        values["state_scale"] = list(self.state_scale)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> AgentConfig:
        """Inverse of `to_dict`; a key unknown or missing raises ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown, missing = set(values) - names, names - set(values)
        if unknown or missing:
            raise ValueError("not an emrl config of this version: " + "; ".join(
                f"{what} keys {', '.join(sorted(keys))}"
                for what, keys in (("unknown", unknown), ("missing", missing)) if keys))
        values = dict(values, state_scale=tuple(values["state_scale"]))
        for name in NETS:
            net = dict(values[name])
            if isinstance(net.get("init_width"), list):
                net["init_width"] = tuple(net["init_width"])
            values[name] = NetConfig(**net)
        return cls(**values)

    def to_json(self) -> str:
        """The config as indented JSON."""
        return json.dumps(self.to_dict(), indent=2)
