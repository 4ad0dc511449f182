# Dynamic plant (paper IV-B / V-B): first-order lag tau = 0.1 s in front of the paper's
# scalar map; default rlses_ros RLS-ES design, same estimator and gain as scalar_rls.yaml
# (the paper gives no dynamic example; its scheme is claimed to apply unchanged).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [7.0]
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
    model: quadratic
    output: newton
    hessian: full
    forgetting: 0.2
    distance_forgetting: 2.0
    initial_covariance: 1000.0
    covariance_max: 1000000.0
    trust_radius: 4.0
    significance: 1.0
    curvature_confidence: 2.0
controller:
  ros__parameters:
    gain: 10.0
