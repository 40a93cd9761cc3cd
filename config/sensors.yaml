# Plant preset "sensors": the realistic drive and noise, with the sensor imperfections of a real
# robot on top -- odometry at 20 Hz (held between messages; diff_drive_controller publishes at
# 50 Hz by default, hitch encoders are often slower), a constant bias on the trailer heading,
# wheels 1 % larger than configured, and a hitch 8 % shorter than the controller believes.
#   --ros-args --params-file config/tractor_trailer.yaml --params-file config/sensors.yaml
#   simulate --plant sensors     (the same two files)
/**:
  ros__parameters:
    accel_limit: 1.0              # |dv/dt| limit (m/s^2), linear.x.max_acceleration
    angular_accel_limit: 2.0      # |domega/dt| limit (rad/s^2), angular.z.max_acceleration
    drive_lag: 0.05               # first-order drive lag (s)

/**/plant_simulator:
  ros__parameters:
    odom_noise_xy: 0.005          # noise on x, y (m, standard deviation)
    odom_noise_yaw: 0.005         # noise on phi, theta (rad)
    hitch_noise: 0.002            # noise on the hitch angle in joint_states (rad)
    odom_delay: 0.03              # odometry arrives this late, stamped when measured (s)
    odom_rate: 20.0               # odometry measured at 20 Hz (the controller runs at 100 Hz)
    heading_bias: 0.02            # the trailer heading reads 0.02 rad (1.1 deg) high
    speed_scale: 1.01             # the wheels are 1 % larger than configured
    true_hitch_length: 0.46       # the real d: 8 % shorter than the nominal 0.5 m

/**/flatness_controller:
  ros__parameters:
    flat_poles: [-1.5, -1.5, -1.5]  # slower than realistic: reversing on 20 Hz odometry (seeds 0-19)
    paper_poles: [-2.0, -2.0]
    v_eps: 0.3
    filter_time_constant: 0.05
    low_speed_fade: true
    fit_plan: true
