"""One config per run: every constant of the actor-critic, with where its value comes from."""

from __future__ import annotations

import dataclasses
import json

from emrl.ngnet import NGnetConfig

ACTORS = ("softmax", "gradient")
CRITICS = ("faithful", "best", "value_gradient")
ACTOR_FITS = ("importance", "quadrature")
ACTOR_UPDATES = ("online", "batch")
VALUE_TARGETS = ("behaviour", "softmax", "greedy")


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    """Constants of the on-line EM actor-critic (Sec. III) for one task; validated.

    Sources: [paper] Yoshimoto, Ishii & Sato (2000); [Doya] Doya (2000); [here] chosen in
    this project, measured by benchmarks/critic_accuracy.py and `emrl reproduce` (tuning seeds
    0-7; the README reports seeds 10-19).
    Time is in control steps of 0.01 s unless a name says otherwise.
    """

    domain: str = "pendulum"
    task: str = "swingup"
    actor: str = "softmax"  # [paper] "softmax" (III-C) or "gradient" (the previous method)
    critic: str = "best"  # "faithful" (13) on-line only; "best": the measured NGnet critic;
    # "value_gradient": the value-gradient critic (`value_gradient` below), the acrobot's
    # default (TASK_CRITICS)
    train_init: str = "default"  # training starts: the task's default [paper] or an init of it
    gamma: float = 0.99  # discount per 0.01 s step; horizon 1 s as Doya's tau = 1 s [Doya]
    temperature: float = 0.5  # T of the soft-max (14), in Q units [here]. Acrobot, tuning
    # seeds 20-27 + 60-67, solved / sum of episodes to success / last-10 success (2026-12-18):
    # 0.25: 16 / 166 / 0.74, 0.5: 16 / 135 / 0.80, 1: 16 / 139 / 0.82 (docs/findings.md)
    hold: int = 10  # steps each sampled action is held; 1 = faithful [here, notes]
    trace_lambda: float = 0.95  # lambda of the lambda-return critic targets; 0 = (13) [here]
    replay_sweeps: int = 3  # passes of the critic over the saved episode; 0 = none [here]
    value_replay: int = 3  # V + A / V + model forms: passes of V over the buffer's decision
    # transitions toward R + gamma^k V(x') after the episode's lambda-return passes. V had
    # followed the last episode's returns only and lost its shape across the upright after
    # the first success (the dips). Pendulum, tuning seeds 20-27 / 0-7, median episodes to
    # success (sum), mean success over the last 10 of 40 episodes, all 8/8 solved: 0: 10.5
    # (101), 0.84 / 11 (95), 0.89; 1: 14 (115), 0.86 / -; 3: 11 (97), 0.95 / 11.5 (113), 0.93
    # (emrl reproduce --seeds 8 --first-seed 20 --tasks pendulum/swingup --actors softmax
    # --no-figures --grid value_replay=1,3). On the 40 held-out seeds, with actor_memory=0,
    # not steadier (0.86 against 0.87) but sooner to the first success (median 11 against
    # 13.5; README) [here]
    value_replay_lambda: float = 0.0  # lambda, per decision step, of those targets: lambda-
    # returns over the buffer's transitions, cut where an episode ends; 0: one-step [here]
    value_target: str = "behaviour"  # V + model form, those passes' one-step targets:
    # "behaviour": R + gamma^k V(x') of the buffered action; "softmax": sum_j pi(u_j|x)
    # Q(x, u_j), the value of the soft-max policy (14) the actor is fitted to, with Q through
    # the model on the quadrature grid; "greedy": max_j Q(x, u_j) (fitted value iteration:
    # toward V*, not the value of the policy that acted). Pendulum, tuning seeds 20-27 / 0-7
    # (emrl reproduce --seeds 8 --first-seed 20 --tasks pendulum/swingup --actors softmax
    # --no-figures --set value_target=softmax), median episodes to success (sum), mean
    # success over the last 10 of 40, all 8/8: softmax 13 (110), 0.97 / 13 (109), 0.96;
    # greedy (20-27) 14.5 (125), 0.95; behaviour 13.5 (114), 1.00 / 13 (112), 0.99. Acrobot:
    # nothing balanced either way (docs/findings.md) [here]
    online_critic: bool = True  # critic learns at every decision step (III-D 1-3) [paper];
    # the pendulum's soft-max actor: False, the critic learns between episodes only
    # (`_SOFTMAX_DEFAULTS`)
    mirror: bool = False  # the critic also replays each episode reflected through the
    # upright (states and actions negated: the pendulum's and the acrobot's dynamics and
    # rewards are symmetric under x -> -x, u -> -u), so its buffer, and the actor's states,
    # hold both. Pendulum (emrl reproduce --seeds 8 --first-seed 20 --tasks pendulum/swingup
    # --actors softmax --no-figures --set mirror=true), median episodes to success (sum),
    # mean success over the last 10 of 40, all solved: seeds 20-27 8.5 (70), 0.99; 0-7 9
    # (78), 1.00; 68-99 (--seeds 32) 8.5 (294), 1.00, against 14 (107), 1.00; 13 (110),
    # 0.99; 12.5 (433), 0.99; policies hold the pole within 0.023 rad of the upright. But
    # hanging still is symmetric too: the policy pushes there with a median 0.7-1.1 N m
    # against 3.2-4.1, and once solved fails the hanging start after 132 of 1526 episodes,
    # 44 of them leaving the pole at the bottom, against 89 of 1318, none (python
    # benchmarks/diagnose_pendulum.py milestones). Not the default (docs/findings.md).
    # Acrobot (value-gradient critic), seeds 20-27: 18.5, 7/8 against 4.5, 8/8 [here]
    mirror_angle: float = 3.1416  # with `mirror`: only the parts of trajectories whose
    # decision states are within this angle (rad; the first angle) of the upright are
    # reflected, so that near the bottom the data stay the learner's own; >= pi: all. 1.5708
    # on the pendulum's 48 tuning seeds (20-27, 0-7, 68-99): median 11 (sum 557), 48/48,
    # pushes 3.9 N m at hanging still, but fails it after 143 of 1411 episodes once solved
    # (7 at the bottom), against the default's 13 (650) and 89 of 1318; 0.5 (seeds 20-27):
    # 13.5 (101), 8/8; 2.64 (seeds 20-27, 0-7): 10.5 (181), 16/16, none at the bottom, but
    # a last-10 hanging success of 0.919 against 0.963 (docs/findings.md) [here]
    value_gradient: bool = False  # the critic is emrl/value_gradient.py's, no NGnets: an
    # affine model of the held action and a linear dV/dx learned by DHP, about the upright;
    # between episodes only. On the acrobot the NGnet critics never gave a target the actor
    # could balance with; this one does (docs/findings.md, "The acrobot learned") [here]
    value_gradient_near: float = 0.1  # its DHP states: the buffer's within this (scaled
    # norm) of the upright; chosen on the buffers of acrobot seeds 0-2 [here]
    value_gradient_min_states: int = 50  # no fit (Q = 0, the actor not fitted) below this
    # many such states; 100 had given median 25.5 against 11.5 on acrobot tuning seeds 20-27
    # (the prototype, benchmarks/acrobot_dhp_learner.py --min-near, commit e69e775); below
    # ~50 DHP diverged [here]
    value_gradient_rounds: int = 100  # DHP value-iteration rounds of each fit [here]
    value_gradient_growth: float = 0.0  # > 0: a DHP fit whose largest coefficient over its
    # last 10 rounds is more than this many times that over the 10 before (diverging), or is
    # not finite, is discarded and the critic keeps its last fit; 0: every fit is kept [here]
    value_gradient_bound: float = 0.0  # > 0: a DHP fit whose largest coefficient exceeds
    # this is discarded as well (huge fits that do not grow); 0: no bound [here]
    value_gradient_stable: bool = False  # a DHP fit whose soft-max policy, fitted affine at
    # its states, makes the affine model's closed loop unstable (spectral radius >= 1) is
    # discarded as well: on acrobot tuning seed 64 (gradient actor) the fields after which
    # nothing balanced had radii 1.3-41, those of solved episodes 0.85-0.92; the acrobot's
    # default for both actors (`_value_gradient`) [here]
    value_gradient_angle: float = 0.25  # rad: the affine model's transitions, every angle
    # within this [here]
    advantage_critic: bool = True  # Q = V(x) + A(x, u), two NGnets [here, notes]
    advantage_buffer: int = 2000  # decision transitions the advantage net replays [here]
    advantage_model: bool = True  # V + model form: Q = R^ + gamma^k V(x^'), see critic.py;
    # slope sign at resolved states 0.9-0.98 against 0.6-0.8 for the A net [here]
    model_sweeps: int = 3  # with model_iterations=0: on-line passes of the V + model
    # form's model over the buffer; 1 is 3x cheaper but slower to learn (seeds 0-7: median
    # 17.5 against 13, 7/8 both) [here]
    model_depth: int = 1  # holds of the V + model form's lookahead in Q: u, then the actor
    # for model_depth - 1 more holds on the model, then V (model-based value expansion,
    # Feinberg et al. 2018): the outcomes of different u spread further apart before V's
    # error is met (benchmarks/diagnose_acrobot.py --depth). 3 on the acrobot: nothing
    # balanced on seeds 0-1 in 15 episodes (README), so 1 stays the default [here]
    model_samples: int = 6000  # > 0: while the buffer is small, the model makes as many
    # more passes as cover this many samples an episode (6000 = model_sweeps x the full
    # buffer: the cost of an episode once the buffer is full, spent early on fewer
    # transitions); 0: model_sweeps passes always (the default until 2026-12-15). The
    # model of the first episodes had seen each transition only 3 times. Critic benchmark
    # (README), episode 5, correlation / resolved slope sign, 16 seeds, the same episodes
    # (--same-episodes): 0.89 / 0.89 against 0.88 / 0.84. Pendulum, tuning seeds 20-27 /
    # 0-7, median episodes to success (sum), mean success over the last 10 of 40, all 8/8
    # solved (emrl reproduce --seeds 8 --first-seed 20 --tasks pendulum/swingup --actors
    # softmax --no-figures --set model_samples=6000): 13.5 (114), 1.00 / 13 (112), 0.99
    # against 13 (122), 0.99 / 13 (112), 0.98 [here]
    model_batch: int = 20  # samples per M-step of those passes (50: 2/4 seeds solved); the
    # pendulum's soft-max actor: 500 (`_SOFTMAX_DEFAULTS`) [here]
    model_iterations: int = 0  # > 0: between episodes the model is fitted by this many
    # batch EM iterations over the whole buffer, from its current units (units produced
    # first for the episode's transitions), instead of model_sweeps / model_samples on-line
    # passes. Tried 2026-12-17, not the default: critic benchmark (README), 16 seeds, the
    # same episodes, episode 5 correlation / resolved sign 0.91 / 0.92 (seeds 0-15) and 0.94
    # / 0.93 (16-31) against 0.89 / 0.89 and 0.91 / 0.88; pendulum tuning seeds 20-27, 0-7,
    # 40-47 (emrl reproduce --seeds 8 --first-seed 20 --tasks pendulum/swingup --actors
    # softmax --no-figures --set model_iterations=5) median 14, 12.5, 12 against 15, 15,
    # 16.5; but batch EM collapses the model's units onto single transitions (median count
    # 1, all 300 units spent by episode 40 in every run looked at, against ~180 units
    # holding ~300 samples each), and on held-out seeds 30-39 and 48-59 three of 22
    # policies lost every start for their last 10+ episodes (docs/findings.md) [here]
    model_width_prior: float = 0.0  # with model_iterations: pseudo-samples of a new unit's
    # shape (covariance diag(model_net.init_width^2)) at each unit's mean in every batch fit,
    # against the collapse above. 1 (with 5 iterations): no collapse (80-89 units); critic
    # benchmark as above 0.91 / 0.90 and 0.94 / 0.93; tuning seeds 20-27 / 0-7 median 13.5
    # (119), last-10 mean 0.80 / 16 (126), 1.00, against the default's 15 (144), 0.90 / 15
    # (141), 0.93: no clear gain; 5: 15 (145), 0.75 / 14.5 (117), 1.00. With
    # model_action_width=2.0 (model_width_prior=1, model_iterations=5): 17.5 (141), 0.87 /
    # 11.5 (101), 0.76 against 14 (107), 1.00 / 13 (110), 0.99, for 0.49 s an episode
    # against 0.63 s (docs/findings.md) [here]
    model_action_width: float = 2.0  # the width in u (scaled by the torque limit, so
    # u in [-1, 1]) of the model's new units; model_net.init_width is their width in the state
    # inputs. Wider than the range of u, so that a unit's gate is set by the state: after 40
    # episodes the model's units span all of u (sd ~0.58, a uniform over [-1, 1]) and each
    # holds the held action's outcome as affine in u, as the torque enters the dynamics
    # (43-56 units against ~170). 0: model_net.init_width in u too (the default until
    # 2026-12-17). Critic benchmark (README), 16 seeds, episode 5, correlation / resolved
    # slope sign, on four draws: 0.91 / 0.93, 0.92 / 0.92, 0.93 / 0.93, 0.91 / 0.90 against
    # 0.89 / 0.89, 0.91 / 0.88, 0.92 / 0.92, 0.90 / 0.87. Pendulum, 32 fresh seeds 68-99
    # (emrl reproduce --seeds 32 --first-seed 68 --tasks pendulum/swingup --actors softmax
    # --no-figures --set model_action_width=2.0, and =0): median episodes to success 12.5
    # (sum 433), 32 / 32, mean success over the last 10 of 40 0.99, against 14.5 (512), 32 /
    # 32, 0.96; on the 8-seed tuning sets it lost twice to rules set before the runs
    # (docs/findings.md) [here]
    model_step: bool = False  # the model learns one 0.01 s control step, (x, u) -> (x' - x,
    # r), from the episodes' every step (hold times the data of a held-action model, and a
    # nearly linear map), and Q composes it `hold` times with u held; it learns only between
    # episodes, from `model_samples` samples an episode drawn from the last advantage_buffer x
    # hold steps. False: one held action, as above. Critic benchmark (README), 16 seeds, the
    # same episodes, episode 5 correlation / resolved sign: 0.91 / 0.88 against 0.89 / 0.89;
    # acrobot: nothing balanced (docs/findings.md) [here]
    actor_fit: str = "quadrature"  # "importance": (20b) as written; "quadrature" [here]
    quadrature_points: int = 9  # u values per state for the normalised soft-max [here].
    # Pendulum (2026-12-18), solved / sum of episodes to success / last-10 success: tuning
    # seeds 40-47 + 60-67 5: 16 / 226 / 0.96, 9: 16 / 222 / 0.96, 17: 16 / 232 / 0.98;
    # 68-99 5: 31 / 454 / 0.95, 9: 32 / 430 / 0.91 (docs/findings.md)
    actor_replay: int = 2000  # > 0: the actor's fit is over the last this many decision
    # states of the critic's buffer (this episode's among them); 0: the episode's [here].
    # The critic's own greedy policy was solving starts long before an actor fitted to one
    # episode's 70 states followed it (benchmarks/diagnose_pendulum.py critic). Pendulum,
    # tuning seeds 0-7, episodes to success median / solved in 40: 0: 28.5, 6/8; 700: 13,
    # 6/8; 2000: 13, 7/8 (emrl reproduce --seeds 8 --grid actor_replay=0,700,2000)
    actor_states: int = 0  # > 0: the actor's fit is over this many of those states, drawn
    # at random each episode; 0: all. 700 halves the actor's cost and learns a little slower
    # (episodes to success, median / solved in 40: tuning seeds 0-7: 13.5, 6/8 against 12.5,
    # 8/8; tuning seeds 20-27: 16, 7/8 against 16.5, 8/8). The pendulum's soft-max actor:
    # 250, weighted (`_SOFTMAX_DEFAULTS`) [here]
    actor_states_weighted: bool = False  # with actor_states: each drawn state counts for
    # (states there) / actor_states of them in the fit, so that its sums are in expectation
    # the whole set's beside the fixed pseudo-samples (actor_anchor, actor_net.prior_samples)
    # instead of that much smaller; False: one each. One fit from the same agent moves the
    # actor 0.96 as far as the whole buffer's at 250 states weighted, 0.47 unweighted (python
    # benchmarks/diagnose_pendulum.py subsample); in learning with B's critic settings, no
    # change measured (tuning seeds 68-99; docs/findings.md, "A weighted subsample") [here]
    max_log_weight: float = 5.0  # clip of log h (20b)/(22) above its mean [here]
    actor_sweeps: int = 1  # passes of the modified on-line EM (actor_update=online) [here]
    actor_update: str = "batch"  # "online": the modified on-line EM (22) [paper]; "batch":
    # `actor_iterations` weighted batch EM iterations over the same samples (the same
    # objective (18)), each unit anchored by `actor_anchor` pseudo-samples of its parameters
    # before the fit (the gradient actor: batch EM toward its Q-ascent targets; its default
    # is per task, `_GRADIENT_UPDATE`). The on-line pass followed its target with about half
    # its amplitude (its units remember ~40 episodes of targets); the batch fit follows it,
    # and exploration is kept by actor_net.min_variance. Pendulum episodes to success, median
    # (sum over seeds), all 8/8 solved in 40 (emrl reproduce --seeds 8 --first-seed 20 / 0
    # --set ...):
    # seeds 20-27: online 16.5 (144); batch, min_variance 1.0: 10.5 (89); 0.3: 12.5 (117);
    # 3.0: 12 (99); actor_anchor 10 (min_variance 0.3): 15 (149); 0.5 (1.0): 12.5 (117).
    # Seeds 0-7: online 12.5 (130); batch 1.0: 10 (89); 0.3: 9.5 (80). Measured before
    # NGnet.fit_grid (the same fit, other last bits): the default there gives 10.5 (101) /
    # 11 (95) [here]
    actor_iterations: int = 3  # batch EM iterations of each fit, from the current units [here].
    # Pendulum, 2 against 3 (2026-12-18), solved / sum / last-10 success: tuning seeds 40-47 +
    # 60-67 16 / 213 / 1.00 against 16 / 222 / 0.96; 68-99 32 / 493 / 0.89 against 32 / 430 /
    # 0.91 (docs/findings.md)
    actor_anchor: float = 2.0  # pseudo-samples of each unit's old parameters in it [here].
    # Pendulum (2026-12-18), solved / sum / last-10 success: tuning seeds 40-47 + 60-67 0.5:
    # 16 / 195 / 1.00, 2: 16 / 222 / 0.96, 8: 16 / 297 / 1.00; 68-99 0.5: 31 / 464 / 0.90, 2:
    # 32 / 430 / 0.91 (docs/findings.md)
    actor_memory: float = 0.8  # the fraction of each unit's old sums kept in the next fit
    # (units average their targets over ~1/(1 - memory) episodes): steadier after the first
    # success. Pendulum, tuning seeds 20-27 / 0-7, median episodes to success (sum), mean
    # success over the last 10 of 40 episodes, all 8/8 solved (emrl reproduce --seeds 8
    # --first-seed 20 --tasks pendulum/swingup --actors softmax --no-figures --grid
    # actor_memory=0.8): value_replay 3: 0: 11 (97) / 11.5 (113), 0.95 / 0.93; 0.8: 13
    # (122) / 13 (112), 0.99 / 0.98. Before value_replay: 0: 10.5 (101) / 11 (95), 0.84 /
    # 0.89; 0.5: 13.5 (121), 0.92 / -; 0.8: 18 (161) / 15.5 (127), 0.98 / 0.94. Again on
    # 2026-12-18, seeds 40-47 + 60-67, solved / sum / last-10: 0.6: 16 / 202 / 0.91, 0.8: 16 /
    # 222 / 0.96, 0.9: 15 / 263 / 0.94 (docs/findings.md) [here]
    replay_batch: int = 20  # samples per M-step between episodes; 1 = step-wise [paper];
    # 20 gave the same learning on seeds 0-1 (to 50%: 20/27 episodes vs 23-27) 6x faster; the
    # pendulum's soft-max actor: 200 (`_SOFTMAX_DEFAULTS`) [here]
    actor_batch: int = 20  # samples per M-step of the on-line actor fit; 1 = step-wise [paper];
    # 180 learned slower (seeds 0-7: median 19 against 13) [here]
    initial_exploration: float = 2.5  # std of the first actor's u, torque units [here]
    actor_grid: int = 0  # > 0: the actor starts as this many units per state dimension [here]
    gradient_step: float = 2.0  # previous method: u target = u + step dQ/du [here]; the
    # pendulum's is 32 (`_TASK_DEFAULTS`), the acrobot's 4
    gradient_noise: float = 1.5  # previous method: exploration noise std [here]; the
    # pendulum's is 3 and the acrobot's 4 (`_TASK_DEFAULTS`)
    state_scale: tuple[float, ...] = (3.1416, 8.0)  # inputs divided by this [here]
    fall_angle: float = 0.0  # > 0: a training episode ends, terminal (V = 0), once an
    # observed angle leaves +-fall_angle rad; 0 = never [here]
    restarts: bool = False  # with fall_angle: a fall does not end the learning episode; the
    # plant is put at a fresh start of the task's distribution and the episode's clock runs
    # on, so that an episode is its time limit of control (10 s on the acrobot) spread over
    # as many starts as it takes. Not the paper's episode (one start); for the acrobot,
    # whose episodes otherwise end ~0.4 s after their start. With the LQR's Q as its critic
    # the actor then solves it in 3, 7 and 4 episodes (seeds 0-2); with its own critic nothing
    # balanced on seeds 0-1 in 20 episodes (docs/findings.md, "Restarts") [here]
    periodic_inputs: bool = True  # angles enter the NGnets as (cos, sin), so that hanging
    # (q = +-pi) is one place, not two ends of the input box [here]
    critic_net: NGnetConfig = NGnetConfig(
        init_width=0.25, init_variance=1.0, prior_samples=1.0, produce_distance=2.0,
        delete_count=0.0, max_units=300, discount_a=0.999, max_discount=0.99,
        ridge=1e-2, min_variance=1e-4)  # V's ridge, pendulum, 2026-12-18: 1e-3 steadier and
    # slower (tuning seeds 68-99: 32 / 32 solved, sum of episodes to success 493 against 430,
    # last-10 success 1.00 against 0.91; 3e-3: 15 / 16 on 40-47 + 60-67; docs/findings.md);
    # the pendulum's soft-max actor gets 1e-3 after 15 episodes (`late_ridge`)
    late_ridge: float = 0.0  # > 0: the critic's ridge (critic_net.ridge: V's, or Q's in the
    # Q form) becomes this after `late_ridge_episode` learning episodes, all of that net's
    # units re-solved then; 0: never. The pendulum's soft-max actor: 1e-3
    # (`_SOFTMAX_DEFAULTS`) [here]
    late_ridge_episode: int = 15  # see late_ridge [here]
    model_net: NGnetConfig = NGnetConfig(  # (x, u) -> (x' - x, R) of a held action [here]
        init_width=0.25, init_variance=0.01, prior_samples=1.0, produce_distance=2.0,
        delete_count=0.0, max_units=300, discount_a=0.999, max_discount=0.999,
        ridge=1e-3, min_variance=1e-6)
    actor_net: NGnetConfig = NGnetConfig(
        init_width=0.08, init_variance=1.0, prior_samples=2.0, produce_distance=2.0,
        delete_count=0.0, max_units=300, discount_a=0.999, max_discount=0.998,
        ridge=1e-2, min_variance=1.0)  # the soft-max actor's exploration floor, sigma >= 1
    # (the acrobot's value-gradient learner: 16, `_value_gradient`)

    def __post_init__(self):
        choices = {"actor": ACTORS, "critic": CRITICS, "actor_fit": ACTOR_FITS,
                   "actor_update": ACTOR_UPDATES, "value_target": VALUE_TARGETS}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}; "
                                 f"got {getattr(self, name)!r}")
        if self.train_init != "default" and (self.domain != "pendulum" or self.train_init not in
                                             ("upright", "bottom", "uniform", "mixed")):
            raise ValueError(f"train_init must be default (or, for the pendulum, upright, "
                             f"bottom, uniform or mixed); got {self.train_init!r}")
        if self.advantage_model and not self.advantage_critic:
            raise ValueError("advantage_model needs advantage_critic (it replaces the A net)")
        if self.model_step and not self.advantage_model:
            raise ValueError("model_step needs advantage_model (it is the model's form)")
        if self.model_iterations and self.model_step:
            raise ValueError("model_step needs model_iterations=0 (the batch fit is the "
                             "held-action model's)")
        if self.model_width_prior and not self.model_iterations:
            raise ValueError("model_width_prior needs model_iterations > 0 (it is the batch "
                             "fit's prior)")
        if self.model_step and not self.model_samples:
            raise ValueError("model_step needs model_samples > 0 (its samples an episode)")
        if self.value_target != "behaviour" and not (
                self.advantage_model and self.value_replay and not self.value_replay_lambda):
            raise ValueError("value_target softmax or greedy needs advantage_model, value_replay "
                             "> 0 and value_replay_lambda = 0 (its Q is the model's)")
        if self.value_gradient and self.domain != "acrobot":
            raise ValueError("value_gradient is for the acrobot only (its V is fitted about "
                             "the upright)")
        if self.value_gradient and (self.online_critic or not self.actor_replay):
            raise ValueError("value_gradient needs online_critic=false and actor_replay > 0; "
                             "use --critic value_gradient")
        if self.restarts and not self.fall_angle:
            raise ValueError("restarts needs fall_angle > 0 (a fall is what starts the next)")
        if self.late_ridge and self.value_gradient:
            raise ValueError("late_ridge is for the NGnet critics (value_gradient has none)")
        if self.model_depth > 1 and not self.advantage_model:
            raise ValueError("model_depth > 1 needs advantage_model (it looks ahead on the model)")
        if self.actor_replay and self.actor == "softmax" and self.actor_fit != "quadrature":
            raise ValueError("actor_replay needs actor_fit quadrature (the weights (20b) need "
                             "the behaviour's densities, which the buffer does not keep); "
                             "set actor_replay=0")
        checks = {
            "gamma": 0 < self.gamma < 1,
            "temperature": self.temperature > 0,
            "hold": isinstance(self.hold, int) and self.hold >= 1,
            "trace_lambda": 0 <= self.trace_lambda <= 1,
            "value_replay_lambda": 0 <= self.value_replay_lambda <= 1,
            "replay_sweeps": isinstance(self.replay_sweeps, int) and self.replay_sweeps >= 0,
            "value_replay": isinstance(self.value_replay, int) and self.value_replay >= 0,
            "model_sweeps": isinstance(self.model_sweeps, int) and self.model_sweeps >= 0,
            "model_samples": isinstance(self.model_samples, int) and self.model_samples >= 0,
            "model_batch": isinstance(self.model_batch, int) and self.model_batch >= 1,
            "model_iterations": isinstance(self.model_iterations, int)
            and self.model_iterations >= 0,
            "model_width_prior": self.model_width_prior >= 0,
            "model_action_width": self.model_action_width >= 0,
            "model_depth": isinstance(self.model_depth, int) and self.model_depth >= 1,
            "advantage_buffer": isinstance(self.advantage_buffer, int)
            and self.advantage_buffer >= 1,
            "quadrature_points": isinstance(self.quadrature_points, int)
            and self.quadrature_points >= 2,
            "max_log_weight": self.max_log_weight > 0,
            "actor_replay": isinstance(self.actor_replay, int) and self.actor_replay >= 0,
            "actor_states": isinstance(self.actor_states, int) and self.actor_states >= 0,
            "actor_sweeps": isinstance(self.actor_sweeps, int) and self.actor_sweeps >= 1,
            "actor_iterations": isinstance(self.actor_iterations, int)
            and self.actor_iterations >= 1,
            "actor_anchor": self.actor_anchor >= 0,
            "actor_memory": 0 <= self.actor_memory < 1,
            "replay_batch": isinstance(self.replay_batch, int) and self.replay_batch >= 1,
            "actor_batch": isinstance(self.actor_batch, int) and self.actor_batch >= 1,
            "initial_exploration": self.initial_exploration > 0,
            "actor_grid": isinstance(self.actor_grid, int) and self.actor_grid >= 0,
            "gradient_step": self.gradient_step > 0,
            "gradient_noise": self.gradient_noise > 0,
            "fall_angle": self.fall_angle >= 0,
            "value_gradient_near": self.value_gradient_near > 0,
            "value_gradient_min_states": isinstance(self.value_gradient_min_states, int)
            and self.value_gradient_min_states >= 1,
            "value_gradient_rounds": isinstance(self.value_gradient_rounds, int)
            and self.value_gradient_rounds >= 1,
            "value_gradient_angle": self.value_gradient_angle > 0,
            "value_gradient_bound": self.value_gradient_bound >= 0,
            "value_gradient_growth": self.value_gradient_growth >= 0 and (
                self.value_gradient_growth == 0 or self.value_gradient_rounds >= 20),
            "mirror_angle": self.mirror_angle > 0,
            "late_ridge": self.late_ridge >= 0,
            "late_ridge_episode": isinstance(self.late_ridge_episode, int)
            and self.late_ridge_episode >= 0,
            "state_scale": len(self.state_scale) > 0 and all(s > 0 for s in self.state_scale),
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name} is out of range: {getattr(self, name)!r}")

    def to_dict(self) -> dict:
        """The config as JSON-able values (nested NGnet configs as dicts)."""
        values = dataclasses.asdict(self)
        values["state_scale"] = list(self.state_scale)
        values["critic_net"] = self.critic_net.to_dict()
        values["actor_net"] = self.actor_net.to_dict()
        values["model_net"] = self.model_net.to_dict()
        return values

    @classmethod
    def from_dict(cls, values: dict) -> AgentConfig:
        """Inverse of `to_dict`; unknown keys raise ValueError. A key missing is read at the
        behaviour from before the option existed (see `_BEFORE_OPTION`)."""
        values = {**_BEFORE_OPTION, **values}
        unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown config keys: {', '.join(sorted(unknown))}")
        if "state_scale" in values:
            values["state_scale"] = tuple(values["state_scale"])
        for name in ("critic_net", "actor_net", "model_net"):
            if isinstance(values.get(name), dict):
                values[name] = NGnetConfig.from_dict(values[name])
        return cls(**values)

    def to_json(self) -> str:
        """The config as indented JSON."""
        return json.dumps(self.to_dict(), indent=2)


# Options whose default is not the behaviour from before they existed: a config written then
# (a run folder's config.json, an agent.npz) lacks the key and ran with this value.
_BEFORE_OPTION = {"actor_update": "online", "value_replay": 0, "actor_memory": 0.0,
                  "model_samples": 0, "model_action_width": 0.0}
# The actor fit of the faithful critic (and the gradient actor's where `_GRADIENT_UPDATE` says
# "online"): the on-line EM, no exploration floor (the gradient actor's net is deterministic).
_ONLINE_ACTOR = dict(actor_update="online",
                     actor_net=dataclasses.replace(AgentConfig.actor_net, min_variance=1e-3))
# The gradient actor's fit per task. Pendulum: the soft-max actor's batch fit toward its own
# targets, which solved 3 of the 16 tuning seeds 20-27 and 0-7 within 40 episodes, the on-line
# pass none (emrl reproduce --seeds 8 --first-seed 20 / 0 --tasks pendulum/swingup --actors
# gradient --grid actor_update=online,batch; docs/findings.md, "The gradient actor's fit").
# Acrobot: on-line with the NGnet critics; the value-gradient critic sets batch (below).
_GRADIENT_UPDATE = {("pendulum", "swingup"): "batch", ("acrobot", "balance"): "online"}


def _faithful(config: AgentConfig) -> AgentConfig:
    """The paper's critic as written: one-step target (13), on-line only, no hold."""
    return dataclasses.replace(config, critic="faithful", hold=1, trace_lambda=0.0,
                               replay_sweeps=0, value_replay=0, online_critic=True,
                               advantage_critic=False,
                               actor_fit="importance", replay_batch=1, actor_batch=1,
                               advantage_model=False, actor_replay=0, periodic_inputs=False,
                               train_init="default", **_ONLINE_ACTOR)


def _value_gradient(config: AgentConfig) -> AgentConfig:
    """The value-gradient critic with the learner it was measured with (docs/findings.md,
    "The acrobot learned"): restarts after a fall at 0.5 rad, a fine quadrature grid (41)
    and an actor fit that follows each episode's target (no memory or anchor, 10 batch
    iterations, ridge 1e-6), its angles as they are (not periodic), and a DHP fit that
    diverges discarded (`value_gradient_growth=2`: over tuning seeds 20-27 and 60-67 16 / 16
    solved, 153 episodes to success summed, last-10 success 0.864, against 16 / 16, 169 and
    0.839 keeping every fit; docs/findings.md, "DHP fits that diverge"), and one whose
    largest coefficient exceeds 1e6 (`value_gradient_bound`: the fields of 32 tuning runs end
    at 1.7e4-7.4e4; no tuning run of rule B reached it; docs/findings.md). The gradient actor
    gets the same batch fit toward its own targets (on-line: 0 / 4 tuning seeds 20-23
    solved, batch: 1 / 4; docs/findings.md). The soft-max actor's units explore with an
    output std of at least 4 N m (`actor_net.min_variance=16`, 1 until 2026-12-18: over tuning
    seeds 20-27 and 60-67 1 / 4 / 16 solved 15 / 16 / 16, summed 179 / 158 / 135 episodes to
    success, last-10 success 0.77 / 0.81 / 0.80; docs/findings.md, "The soft-max actor's
    exploration floor"; 64: 16 / 211 / 0.94). A memory of 0.5 in the fit was slower for both
    actors (soft-max 15 / 290 / 0.82 against 16 / 135 / 0.80, gradient 14 / 334 / 0.63
    against 16 / 216 / 0.76). A fit whose policy leaves the model's closed loop unstable is
    discarded too (`value_gradient_stable`, since 2026-12-18 for the soft-max actor: tuning
    seeds 20-27 + 60-67 16 / 124 / 1.00 against 16 / 135 / 0.80, fresh seeds 100-115 16 / 142
    / 1.00 against 16 / 166 / 0.89; and, by a rule of its own on fresh seeds 116-131, for the
    gradient actor: 16 / 202 / 0.98 against 16 / 217 / 0.63, where on the tuning seeds it had
    given 15 / 213 / 0.96 against 16 / 216 / 0.76; docs/findings.md, "Fields that leave the
    model's loop unstable").
    Acrobot only (`AgentConfig` checks)."""
    actor_net = dataclasses.replace(config.actor_net, ridge=1e-6)
    if config.actor == "softmax":
        actor_net = dataclasses.replace(actor_net, min_variance=16.0)
    return dataclasses.replace(config, critic="value_gradient", value_gradient=True,
                               value_gradient_stable=True,
                               online_critic=False, advantage_critic=False,
                               advantage_model=False, replay_sweeps=0, value_replay=0,
                               fall_angle=0.5, restarts=True, periodic_inputs=False,
                               quadrature_points=41, actor_update="batch", actor_memory=0.0,
                               actor_anchor=0.0, actor_iterations=10, actor_net=actor_net,
                               value_gradient_growth=2.0, value_gradient_bound=1e6)


_TASK_DEFAULTS = {
    # T = 0.15 and mixed starts: seeds 0-3, 4/4 solved within 40 episodes (T = 0.1: 3/4,
    # T = 0.25: 2/3 with nu1 = 4); upright starts alone never learned to swing up from hanging.
    # T again on 2026-12-18, tuning seeds 40-47 + 60-67, solved / sum / last-10 success:
    # 0.075: 16 / 215 / 0.93, 0.15: 16 / 222 / 0.96, 0.3: 16 / 278 / 0.92 (docs/findings.md).
    # Starts again the same day, the same seeds: uniform 16 / 297 / 0.95 against mixed's above.
    # The gradient actor's step 32 (2 until 2026-12-18; at the bottom dQ/du is nearly flat):
    # tuning seeds 20-27 + 0-7 solved 3 / 16 with step 2, 9 with 4, 16 with 8; on 40-47 +
    # 60-67, 8 / 16 / 32 summed 386 / 283 / 248 episodes to success, 16 / 16 each; on 68-83,
    # 32 / 64 / 128 summed 288 / 264 / 309 (64 short of the 10% asked; docs/findings.md,
    # "The gradient actor's step").
    # The gradient actor's exploration noise (std of u, N m; 1.5 on the pendulum and 2 on the
    # acrobot until 2026-12-18), tuning seeds, 40 episodes, pooled solved / sum of episodes to
    # success / last-10 success mean: pendulum (40-47 + 60-67) 0.75: 15 / 351 / 0.81, 1.5:
    # 16 / 248 / 0.97, 3: 16 / 187 / 1.00, 6: 16 / 199 / 0.97; acrobot (20-27 + 60-67) 1: 16 /
    # 419 / 0.69, 2: 14 / 409 / 0.72, 4: 16 / 216 / 0.76, 8: 16 / 299 / 0.93 (docs/findings.md,
    # "The gradient actor's exploration noise").
    ("pendulum", "swingup"): dict(state_scale=(3.1416, 8.0), initial_exploration=2.5,
                                  actor_grid=13, temperature=0.15, gradient_step=32.0,
                                  gradient_noise=3.0, train_init="mixed"),
    ("acrobot", "balance"): dict(state_scale=(0.3, 0.6, 2.0, 4.0), initial_exploration=3.0,
                                 temperature=0.5, gradient_step=4.0, gradient_noise=4.0,
                                 gamma=0.99),
}


# The soft-max actor's learner per task with the `best` critic, beyond `_TASK_DEFAULTS` (the
# gradient actor and the faithful critic keep `AgentConfig`'s values). Pendulum:
# V's ridge 1e-3 after 15 episodes (`late_ridge`, since 2026-12-18; for the gradient actor a
# tie on 68-99, 32 / 380 / 2 / 0.95 against 32 / 378 / 2 / 0.93, information outside the
# rule), pooled solved / sum of episodes to success / runs ending below 90% of the set /
# last-10 success: tuning seeds 68-99 32 / 421 / 1 / 0.99 (after 10: 32 / 446 / 3 / 0.98)
# against 32 / 430 / 3 / 0.91; fresh seeds 100-131 32 / 432 / 3 / 0.94 against 32 / 446 / 6 /
# 0.89; after adoption, 132-163 31 / 472 / 1 / 0.99 against 31 / 479 / 4 / 0.92, held-out a
# tie (docs/findings.md, "V's ridge lowered after 15 episodes").
# Setting X (since the evening of 2026-12-23; before it model_batch 20, replay_batch 20, the
# on-line critic step within the episode, all the buffer's states in the actor's fit): a
# quarter of the cost of a learning episode (docs/findings.md, "Speed"), and on fresh seeds
# 164-227 as good as the learner before it (experiment X2). Setting X' (X with value_replay
# 2), the default on 2026-12-23 until rule CC: 228-291 63 / 927 / 3 / 0.99 against 63 / 919 /
# 5 / 0.98 (experiment X3); 292-355 64 / 948 / 3 / 0.98 against 64 / 910 / 4 / 0.95 (rule AA),
# but the critic benchmark's targets missed on two of four draws. Rule CC: X on fresh seeds
# 420-483 64 / 892 / 1 / 0.99 against X''s 64 / 874 / 4 / 0.97, the critic benchmark's
# targets met on all four draws, 0.130-0.148 s a learning episode (docs/findings.md,
# "Setting X adopted").
_SOFTMAX_DEFAULTS = {
    ("pendulum", "swingup"): dict(late_ridge=1e-3, model_batch=500, replay_batch=200,
                                  online_critic=False, actor_states=250,
                                  actor_states_weighted=True),
}


# The critic each task learns with by default: on the acrobot no NGnet critic balanced
# anything (README), the value-gradient critic solved 8 / 8 tuning seeds 20-27, median 4.5
# episodes (emrl reproduce --seeds 8 --first-seed 20 --tasks acrobot/balance --actors softmax
# --critics value_gradient; docs/findings.md)
TASK_CRITICS = {("acrobot", "balance"): "value_gradient"}


def default_critic(domain: str, task: str) -> str:
    """The critic variant a task learns with unless told otherwise (`TASK_CRITICS`)."""
    return TASK_CRITICS.get((domain, task), "best")


def default_config(domain: str, task: str, actor: str = "softmax",
                   critic: str = "default") -> AgentConfig:
    """The documented defaults of a task, for the given actor and critic variant ("default":
    the task's, `default_critic`)."""
    if (domain, task) not in _TASK_DEFAULTS:
        valid = ", ".join(f"{d} {t}" for d, t in _TASK_DEFAULTS)
        raise ValueError(f"no learner config for {domain} {task}; valid: {valid}")
    if critic == "default":
        critic = default_critic(domain, task)
    if critic not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(CRITICS)}; got {critic!r}")
    config = AgentConfig(domain=domain, task=task, actor=actor, critic="best",
                         **_TASK_DEFAULTS[(domain, task)])
    if actor == "gradient":
        config = dataclasses.replace(config, **dict(
            _ONLINE_ACTOR, actor_update=_GRADIENT_UPDATE[(domain, task)]))
    elif critic == "best":
        config = dataclasses.replace(config, **_SOFTMAX_DEFAULTS.get((domain, task), {}))
    if critic == "value_gradient":
        return _value_gradient(config)
    return _faithful(config) if critic == "faithful" else config


def _parse_value(text: str, current):
    """Parses `text` as the type of `current` (bool, int, float, str); "a,b" is a tuple."""
    if "," in text:
        return tuple(float(v) for v in text.split(","))
    if isinstance(current, bool):
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise ValueError(f"expected true or false, got {text!r}")
    if isinstance(current, int):
        return int(text)
    if isinstance(current, float):
        return float(text)
    if isinstance(current, tuple):
        return tuple(float(v) for v in text.split(","))
    return text


def parse_overrides(items: list[str]) -> dict[str, str]:
    """`KEY=VALUE` strings (the command lines' `--set`) as a dict; a malformed one raises."""
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes KEY=VALUE, got {item!r}")
        overrides[key] = value
    return overrides


def with_overrides(config: AgentConfig, overrides: dict[str, str]) -> AgentConfig:
    """Applies `key=value` overrides; `critic_net.ridge` reaches into the nested configs."""
    values = config.to_dict()
    for key, text in overrides.items():
        head, _, tail = key.partition(".")
        if head not in values or (tail and not isinstance(values[head], dict)) or (
                isinstance(values[head], dict) and not tail):
            raise ValueError(f"unknown config key {key!r}")
        current_obj = getattr(config, head)
        if tail:
            if tail not in values[head]:
                raise ValueError(f"unknown config key {key!r}")
            current = getattr(current_obj, tail)
            target = values[head]
        else:
            current, target, tail = current_obj, values, head
        try:
            target[tail] = _parse_value(text, current)
        except ValueError as error:
            raise ValueError(f"bad value for {key}: {error}") from None
    return AgentConfig.from_dict(values)

