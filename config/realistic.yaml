# Plant preset "realistic": a tractor behind ros2_control's diff_drive_controller, with real
# sensors -- and the controller tuning that goes with it. An overlay on tractor_trailer.yaml:
#   --ros-args --params-file config/tractor_trailer.yaml --params-file config/realistic.yaml
#   simulate --plant realistic     (the same two files)
# The drive (both nodes: the plant has it, the controller knows it):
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
    true_hitch_length: 0.525      # the real d: 5 % longer than the nominal 0.5 m

/**/flatness_controller:
  ros__parameters:
    flat_poles: [-2.0, -2.0, -2.0]  # slower than the ideal -6: margin for the lag and delay
    paper_poles: [-2.0, -2.0]
    v_eps: 0.3                    # regularise 1/v below 0.3 m/s (noise at low speed)
    filter_time_constant: 0.05    # odometry observer (s)
    low_speed_fade: true          # no turning on the spot at rest (noise would swing the hitch)
    fit_plan: true                # slow a plan the drive cannot follow
