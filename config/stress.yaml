# Plant preset "stress": a slow, laggy drive with poor, late odometry and a badly known hitch.
# An overlay on tractor_trailer.yaml, like realistic.yaml.
/**:
  ros__parameters:
    accel_limit: 0.5              # (m/s^2)
    angular_accel_limit: 1.0      # (rad/s^2)
    drive_lag: 0.15               # (s)

/**/plant_simulator:
  ros__parameters:
    odom_noise_xy: 0.02           # (m)
    odom_noise_yaw: 0.02          # (rad)
    hitch_noise: 0.01             # (rad)
    odom_delay: 0.1               # (s)
    true_hitch_length: 0.575      # 15 % longer than the nominal 0.5 m

/**/flatness_controller:
  ros__parameters:
    flat_poles: [-1.0, -1.0, -1.0]  # slower than realistic: 0.25 s of lag + delay
    paper_poles: [-1.0, -1.0]
    train_pole: -0.7              # a train's flat law (hitch_lengths): slower too (-1 oscillated backing)
    v_eps: 0.3
    filter_time_constant: 0.1
    low_speed_fade: true
    fit_plan: true
