# Vehicle preset "tugger": a tractor pulling two carts, each hitched on the previous axle
# (d_1 = d_2 = 0.5 m); the last cart's axle midpoint is the tracked point K. An overlay, over
# the package's file and any plant preset (the controller and the plant read it):
#   ros2 launch tractor_trailer_ros sim.launch.py plant:=realistic \
#     params_file:=$(ros2 pkg prefix tractor_trailer_ros)/share/tractor_trailer_ros/config/tugger.yaml
#   simulate --plant realistic --params-file config/tractor_trailer.yaml \
#     --params-file config/realistic.yaml --params-file config/tugger.yaml
# Laws: flat (the exact tracker of an on-axle train) or mpc (any train; hitch_offsets > 0).
# With mpc, add mpc_jit: true (gcc, about a minute once, cached): interpreted, a train's solve
# p99 is 40-65 ms against 13-22 ms compiled (bench/mpc.py --trains-only [--jit]).
/**:
  ros__parameters:
    hitch_lengths: [0.5, 0.5]     # d_1, d_2 (m): each cart's axle to its hitch point
    hitch_offsets: [0.0, 0.0]     # a_1, a_2 (m): each hitch behind the previous axle
