"""Normalized Gaussian network (NGnet) and its on-line EM, eq. (1)-(9) of the paper.

`NGnet` and `NGnetConfig`; the model is in `model.py`, its on-line EM in `online.py`, its
batch EM in `batch.py`.

Yoshimoto, Ishii & Sato (2000), Sec. II, after Sato & Ishii (2000). Knows nothing of RL.

Shapes: M units, input x in R^N, output y in R^D, x~ = (x', 1)' in R^K with K = N + 1.

What is stored. The on-line EM keeps, per unit, discounted sums of the sufficient statistics
x~ x~' (whose last row holds x' and 1), y x~' and |y|^2, weighted by the posterior (6), packed
in one array so that the step-wise update (7a) is a few NumPy calls. The parameters depend only
on ratios of these sums, so the normalisation eta(t) of (6) cancels from them; eta(t) of (7b) is
kept for the unit usage <<1>>_i(t), the paper's discounted mean of P_i. The M-step re-solves the
parameters from them each step (8a), (8d), (8e), (9): with N + 1 <= 7 this is as cheap as the
rank-one recursion (8b)-(8c), and it is the same estimator. The solve goes through the
Cholesky factor of the normalised matrix A_i = <<x~ x~'>>_i / <<1>>_i + diag(r_i I, 0), whose
top-left Schur complement is the regularised covariance Sigma_i + r_i I, so that
    x~' A_i^{-1} x~ = 1 + (x - mu_i)' (Sigma_i + r_i I)^{-1} (x - mu_i),
    log|A_i| = log|Sigma_i + r_i I|,
and one factor gives the log-determinants (1b), A_i^{-1} = U_i' U_i (U_i = L_i^{-1}) and W~_i
(8d). The E-step's distances x~' A_i^{-1} x~ of a batch are one matrix product, of the
flattened x~ x~' (the statistics' own first block) with the flattened A_i^{-1}.

The numerical traps of on-line EM and their guards (see the notes):
1. first datum: every unit starts from prior pseudo-counts (`prior_samples`), so eta(t) = 1
   never wipes a unit out and no matrix is ever singular;
2. starved units: each unit forgets in its own time, by lambda(t)^P_i(t) (weight-dependent
   forgetting) instead of lambda(t): a unit that explains nothing neither decays to underflow
   nor is overwritten by far-away samples. While lambda(t) -> 1 this is the paper's estimator
   exactly (the same ratios); with a cap lambda < 1 it forgets per sample it explained;
3. negative variance: sigma_i^2 from (8e) is clamped to `min_variance`;
4. singular inputs: the covariance is regularised by r_i = ridge tr(Sigma_i) / N + ridge_floor;
5. frozen learning rate: lambda(t) is capped by `max_discount` < 1, so learning stays alive.
"""

from emrl.ngnet.config import NGnetConfig
from emrl.ngnet.model import NGnet

__all__ = ["NGnet", "NGnetConfig"]
