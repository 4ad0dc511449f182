# Extremum seeking on your own running system: no simulated plant (rlses_run: plant: none).
# y_from_topic reads y from a topic of your system, theta_to_params applies theta to a
# parameter of one of its nodes; estimator, controller and recorder run as in every scenario,
# in real time (README, "Your own system"). Adapt the two adapter sections to your system.
#
# Shipped for the example examples/mass_spring_pid.py: a PID holds a mass on a spring on a
# square-wave reference; it publishes the RMS tracking error over the last period on
# /tracking_error (std_msgs/Float64). ES minimises it (sign -1) over the derivative gain kd,
# from kd = 3 (underdamped). Optimum kd* = 9.6326 (`.venv/bin/python examples/mass_spring.py`;
# sqrt(m (k + kp)) - c = 9 if the response settled completely between edges).
# Choices where the example, not the paper, sets the numbers:
# - dither 1.0 sin(2 t) on kd: the RMS error is an average over the last 0.5 s and the loop
#   needs about 0.1 s to follow a gain change, so y lags theta by about 0.3 s; at 2 rad/s
#   that is 0.6 rad of phase, which the local quadratic fit tolerates (an offline replica
#   with 20-240 ms of extra delay: docs/own_system.md). An amplitude of 1 moves the RMS by
#   about 0.3 % near the optimum, which the noise-free signal resolves.
# - rate 50 Hz: the estimator and controller run 25 samples per dither period; theta_to_params
#   sets kd at most 50 times a second (one parameter service call each).
# - forgetting 0.5 1/s: the fit remembers about 2 s (4 dither periods) at rest; the map is
#   not quadratic over the range kd travels, so the memory must stay short while it moves
#   (distance_forgetting 0.3, the default).
# - gain 0.5 1/s: the Newton step moves theta_hat towards the fitted optimum with a time
#   constant of 2 s, slow against the dither so that the fit keeps up.
# - bounds: the example rejects kd < 0 (and unstable gains); theta_min and value_min keep
#   theta_hat and the applied kd >= 0.5.
# - duration 40 s of wall time from the first y (the run's own clock: real time).
/**:
  ros__parameters:
    rate: 50.0
    theta0: [3.0]
    dither_amplitude: [1.0]
    dither_frequency: [2.0]
rlses_run:
  ros__parameters:
    plant: none
    estimator: rls_estimator
y_from_topic:
  ros__parameters:
    topic: /tracking_error
    type: std_msgs/msg/Float64
    field: data
    sign: -1
    duration: 40.0
theta_to_params:
  ros__parameters:
    target_node: /mass_spring_pid
    parameter_names: [kd]
    value_min: [0.5]
estimator:
  ros__parameters:
    model: quadratic
    output: newton
    forgetting: 0.5
    distance_forgetting: 0.3
    initial_covariance: 1000000.0
controller:
  ros__parameters:
    gain: 0.5
    theta_min: [0.5]
    theta_max: [60.0]
