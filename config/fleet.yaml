# The fleet's layer (`fleet`): read after the default file and each vehicle's plant preset, before
# any --params-file. A ROS 2 params file; besides /** and the node sections, a section
# /agv<i>/** (or /agv<i>/<node>) gives vehicle i its own values, e.g.
#   /agv2/**:
#     ros__parameters:
#       hitch_length: 0.6                 # this tractor's hitch (m)
#   /agv3/trajectory_publisher:
#     ros__parameters:
#       route_file: dock     # this vehicle drives a route (config/routes) instead of the S-curve
#   ros2 run tractor_trailer_ros fleet --vehicles 3 --plant realistic,stress --params-file mine.yaml
/**/flatness_controller:
  ros__parameters:
    # a command as soon as a vehicle's odometry arrives, one transport after it: with the timer,
    # the wait for the next tick (0-10 ms) follows the phase of two timers, so a vehicle's
    # tracking error moves from run to run and with the load of its neighbours (README, fleet)
    trigger: odometry
