# Example QoS overrides for mpc_node and plant_node (ROS 2 parameter file, load it after
# config/mpc.yaml / config/plant.yaml with --params-file). Every publisher and subscription of
# the two nodes accepts read-only start-up parameters
#   qos_overrides.<fully resolved topic>.<publisher|subscription>.<history|depth|reliability>
# The topic is the resolved name: /odom in the root namespace, /uav1/odom for a vehicle in
# /uav1. Defaults: odom subscription best_effort depth 5 (matches reliable and best-effort
# odometry), cmd/wrench reliable keep_last 10, plant odom publisher reliable keep_last 100.
#
# Example: a vehicle driver that takes sensor-data (best-effort) commands and only ever wants
# the newest odometry sample.
/**/mpc_guidance:
  ros__parameters:
    qos_overrides:
      /cmd/wrench:
        publisher:
          reliability: best_effort
          depth: 1
      /odom:
        subscription:
          depth: 1
