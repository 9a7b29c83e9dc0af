# ROS 2 parameter file of plant_node (node quad_plant), see quad_mpc_ros/nodes/plant_node.py.
# The key matches the node in any namespace. Vehicle values (vehicle.m, vehicle.l, vehicle.ix,
# ..., dt) default to the QBall 2 table in quad_mpc_ros.core.model.params; add them here to override.
/**/quad_plant:
  ros__parameters:
    use_sim_time: false          # the plant is the clock source in lockstep mode
    mode: lockstep               # lockstep | realtime
    substeps: 4                  # RK4 sub-steps per sampling time
    initial_position: [-5.0, -4.5, -6.5]   # paper start (m), also used by the reset service
    initial_yaw: 0.0
    command_timeout: 0.5         # wall s to wait for a command (lockstep) / before hover (realtime)
    max_retries: 2               # lockstep: re-publish a step this often, then hold the last command
    max_steps: 0                 # lockstep: pause after this many steps until reset (0 = never)
    autostart: true              # configure + activate at start; false: wait for a lifecycle
                                 # manager or the first reset call
    min_subscribers: 0           # lockstep: hold each step until odom has this many subscribers
    odom_rate: 0.0               # realtime: odometry rate (Hz); 0 = one sample per dt. Set in
                                 # lockstep mode, odom_* are rejected (one message per dt there)
    odom_jitter: 0.0             # realtime: intervals uniform in [1 - j, 1 + j] / odom_rate, j <= 0.9
    odom_dropout: 0.0            # realtime: probability a sample is integrated but not published
    odom_outage: 0.0             # realtime: s without odometry (0 = none; not mpc_node's odom_gap) ...
    odom_outage_at: 0.0          # ... starting this many s after the episode start
    odom_seed: 0                 # realtime: seed of the jitter and drop-out draws
    odom_latency: 0.0            # realtime: s each published sample is held back (whole samples;
                                 # stamped with its sample time): a known latency for latency_compensation
    wind_force: [0.0, 0.0, 0.0]  # N, world frame: a constant force on the vehicle (wind); the MPC
                                 # does not know it (offset-free mode estimates it)
    publish_clock: true          # lockstep: rosgraph_msgs/Clock on the relative topic "clock"
    world_frame: world           # REP-105 names (odom, map) work; set the MPC's world_frame alike
    body_frame: base_link
    hardware_id: ""              # /diagnostics hardware_id; "" = the namespace (or node name)
