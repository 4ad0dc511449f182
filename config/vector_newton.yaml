# Newton-based ES (Ghaffari, Krstic & Nesic 2012, Automatica 48, "Multivariable
# Newton-based extremum seeking"): gradient G = LPF[M(t) y_hp] and Hessian H = N(t) y_hp by
# demodulation of the high-passed output, a Riccati filter Gamma' = w_r Gamma - w_r Gamma H
# Gamma for the inverse Hessian, and the controller theta_hat' = k (-Gamma G): averaged,
# theta_hat' = -k (theta_hat - theta*) whatever the curvature.
# The same dither frequencies and high-pass as the tuned classical scenario
# (config/vector_classical.yaml); tuned by 'benchmarks/tune_newton.py --seeds 6' (grids:
# gain {1, 3, 10} x lowpass {0, 2, 6} x riccati {0.5, 2, 8} rad/s x Gamma(0) {0.1, 1, 10} x
# the designer's guess -1/|h''| at the paper's optimum (81 points), then gain
# {0.5, 1, 2, 4, 10} x lowpass {2, 6} x riccati {1, 2, 4} x Gamma(0) {1, 10} x guess x
# dither amplitude {a, 2 a} of the classical (120 points); criterion the median settle time
# (theta_hat within +-2 %), ties: final error). Best: gain 0.5, lowpass 2, riccati 2, Gamma(0) -0.09091: 15.07 s on 6 seeds.
# Gamma(0) is prior knowledge the RLS design does not get (a curvature guess); the
# eigenvalue bounds keep Gamma in [-100, -0.001] x |Gamma(0)| (the Riccati diverges where the
# low-passed Hessian estimate crosses 0; see rlses_ros/core/newton_demod.py).
# Measured: docs/paper_reproduction.md.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.02, 0.02]
    dither_frequency: [60.0, 82.2]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: newton_demod_estimator
plant:
  ros__parameters:
    map: paper_vector
    noise_sigma: 0.05
    seed: 1
    duration: 30.0
estimator:
  ros__parameters:
    highpass_frequency: 12.0
    lowpass_frequency: 2.0
    riccati_frequency: 2.0
    initial_inverse_hessian: [-0.090909]
    inverse_hessian_bounds: [9.0909e-05, 9.0909]
controller:
  ros__parameters:
    gain: [0.5, 0.5]
