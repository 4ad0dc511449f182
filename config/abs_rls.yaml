# ABS wheel, wet road (paper VI-C): mu_max 0.80 at lambda* 0.131, v0 30 m/s, v_stop 1 m/s,
# sigma 0.1 m/s^2 on dv/dt; default rlses_ros RLS-ES design.
# Paper values kept: m 400, R 0.3, I 1.7, B 0.01 (plant defaults).  The paper's beta 0.95 and
# k = -0.01 belong to its literal scheme (config/paper/abs_rls.yaml); here the same
# quadratic/Newton design as the static maps is used.
# Chosen: initial slip reference 0.05 (paper silent; the plant default), dither 0.02 sin 7t
# (the paper gives a dither only for the classical scheme).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.02]
    dither_frequency: [7.0]
rlses_run:
  ros__parameters:
    plant: abs_wheel_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    road: wet
    v0: 30.0
    v_stop: 1.0
    noise_sigma: 0.1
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
