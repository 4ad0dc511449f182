# Dynamic plant (section II-B / IV-B): the scalar map of VI-A behind a first-order lag,
# x' = (u - x)/tau, tau = 0.1 s, y = h(x). The paper gives no dynamic example; this one
# keeps the VI-A map, theta0 and noise so the two studies compare.
# The default design of scalar_rls.yaml, with what the lag forces (one set for every
# dynamic plant):
# - input_lags [0.1]: the estimator regresses y on theta seen through 1/(tau s + 1), the
#   designer's estimate of the plant's time constant. A bank of lag models chosen by their
#   prediction error (input_lags [0, 0.03, 0.1, 0.3, 1]) was measured and does not pick the
#   right lag (the one-step prediction hardly depends on it at this dither): see
#   docs/paper_reproduction.md, "Tracking".
# - dither 3 rad/s (phase lag 17 deg through tau 0.1 s) instead of 30 rad/s (72 deg), and
#   with it level_memory 2 s and short_forgetting 0.5 1/s: the level and the short twin must
#   remember about a dither period (2.1 s), or the level absorbs the dither signal.
#   rate_memory 0 (default 0.3 s): no rate of the level here; at 1.5 x level_memory it had
#   no drift to follow and cost (tracking.py --set tuning --seeds 10: lag_tau_1's limit
#   cycle 0.085 -> 0.115 a, lag_tau_0.3's 0.34 -> 0.45 a).
# - trust_radius 2 dither amplitudes (default 4): the larger steps drive the lag into a
#   limit cycle around the optimum.
# Not met with these (or any) settings of this step law: settle <= 5 s for every tau in
#   [0.02, 1] s not told. The step is taken from the lagged centre, so the error decays at
#   most at 1/(2 tau) whatever the gain: tau >= 0.65 s cannot settle in 5 s even when told
#   tau (the bound and the oracle runs: docs/paper_reproduction.md, "Tracking"). Nor with
#   a retold lag alone: told 0.07 instead of 0.1 it never settles (the approach's
#   data misplaced by the lag error bias the model's optimum for its long memory), and the
#   dither's phase gives the lag that exactly only while theta_hat rests at the start
#   (benchmarks/lag_bound.py); a phase-selected bank and a residual-gradient step were
#   measured and not kept (same section).
# - lag_test true: the estimator tests its lag on the last 4 s at each rest after an
#   approach (a polynomial in position through each of lag_candidates, 0 and 0.01-1.7 s x
#   1.25^k); where another lag fits y by z 4 better, the best is not at the grid's end and
#   the near-best lags are one narrow run, every model restarts from a local fit through
#   that lag, retold it (rlses_ros/core/rls_tracking_lag.py; the prototype
#   benchmarks/lag_gate.py --design3). Inactive for N > 2 (the told lag only).
#   Once a lag is retold, the step is taken from theta_hat, not from the lagged centre
#   (c + Delta - theta_hat, a Smith predictor with the retold lag): the lag leaves the loop.
#   Measured (tracking.py --set tuning --seeds 20 --cases lag_tau_*, untold tau, without ->
#   with the test, then with the predictor): tau 0.02 16.21 / never -> 2.46 / 14.52 -> 2.49 /
#   14.53 s, tau 0.1 (this study, never retold) 1.06 / 2.66 s unchanged seed for seed,
#   tau 0.3 17.48 / never -> 5.03 / 14.23 -> 3.81 / 13.04 s, tau 1 never -> 28.60 / never ->
#   20.83 / never. The retell's local fit is pooled with a curvature prior (100 x
#   curvature_prior, rls_tracking_pool.py): a fit that leaves H undetermined at a long lag's
#   overshoot restarts a model that steps along g instead of creeping (tau 0.02 1.69 /
#   14.98 s, 0.3 3.69 / 8.89 s, 1 27.01 / never: the median between two clusters of seeds,
#   the mean unchanged; paper map 0.45 7.66 -> 5.78 s).
#   Not met with it: settle <= 5 s at tau >= 0.45, the worst seeds (9-19 s at every tau but
#   the told one: a rest 0.15-0.4 a off with no later test due) and tau >= 0.65 s (the
#   bound above binds until the lag is retold); a lag within a factor of about 1.5 of the
#   told one is not told apart (the test keeps the told lag) (docs/paper_reproduction.md,
#   "where the time goes after the lag is told"). A test is also due where theta_hat
#   reverses after a move of >= 1 a, so a loop that swings and never rests is tested (a
#   retell there refused where the near-best lags reach a grid end): own weak quadratics
#   behind tau 0.5-1 s untold lost their 20-39 a limit cycles (docs/paper_reproduction.md,
#   "a loop that never rests"). Held out
#   (10 seeds): no limit cycle above 0.44 a; the paper vector map behind tau 0.15 had one of
#   5.8 a on one seed before the test's dof (n - q) and grid-end checks, 0.11 a with them
#   (docs/paper_reproduction.md, "the two held-out limit cycles traced").
# start_significance 0: the start-up rule of the static maps (no kick at theta*) is off here: at
# this slow dither it slowed the lag cases (tracking.py, 10 seeds: tau 0.1 1.08 -> 1.19 s,
# worst 2.65 -> 16.2 s; tau 1 limit cycle worst 0.12 -> 24.6 a).
# Measured: docs/paper_reproduction.md.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: dynamic_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_scalar
    tau: 0.1
    noise_sigma: 0.05
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    model: tracking
    forgetting: 0.05
    distance_forgetting: 0.3
    trust_radius: 2.0
    input_lags: [0.1]
    level_memory: 2.0
    rate_memory: 0.0
    short_forgetting: 0.5
    start_significance: 0.0
    lag_test: true
controller:
  ros__parameters:
    gain: 10.0
