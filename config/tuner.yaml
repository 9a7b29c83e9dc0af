# ROS 2 parameter file of tuner_node (node fala_tuner), see quad_mpc_ros/nodes/tuner_node.py.
/**/fala_tuner:
  ros__parameters:
    use_sim_time: true
    out_dir: ""                  # '' = runs/tune_ros, or runs/tune_ros/<ns> in a namespace:
                                 # history.csv, probabilities.csv, checkpoint.json,
                                 # learned_weights.yaml, summary.json (+ figures)
    seed: 0
    max_iterations: 20000
    episode_steps: 150           # Nt (SPEC 7)
    target: [0.0, 0.0, 0.0]      # m; sent to the MPC with every weight set
    autostart: true              # false: wait for fala/start
    resume: false                # continue the run in out_dir
    overwrite: false             # start afresh over a run in out_dir
    plots: true                  # fig2_probabilities.png, cost_per_iteration.png (as quad-mpc tune)
    service_timeout: 5.0         # s per service call (MPC set_parameters, plant reset)
    episode_timeout: 60.0        # wall s per episode
    max_attempts: 3              # attempts per episode before the run fails
    init_from: ""                # warm start: a run directory (its probabilities.csv); '' = uniform
    init_softening: 0.5          # a: p = (1-a) p_run + a/|actions|
    reinforcement: paper         # eq. 15 variant: paper | spec
    learning_rate: 0.01          # lambda (eq. 17)
    reward_bound: 20.0           # Rb (eq. 16)
    convergence_threshold: 0.95
    mpc_node: mpc_guidance
    apply_weights: best          # best | learned | none: set on the MPC at the end
    shutdown_on_finish: false
    batch: 0                     # weight sets per FALA update (0: one per vehicle, i.e. 1)
    weight_units: physical       # the MPC's weight_units: the units tuned in (bringup --weight-units)
    # how each episode starts (docs/tuning-protocol.md): teleport = call the plant's reset
    # (lockstep, stamps restart at 0); fly_back = fly to start_position with safe_weights, settle
    # within settle_position m / settle_velocity m/s for settle_time s (odometry time), then fly
    episode_reset: teleport      # teleport | fly_back
    start_position: [-5.0, -4.5, -6.5]  # m; fly_back: every episode's start
    safe_weights: ""             # fly_back weights: '' = best so far (else the MPC's), or a spec/file
    settle_position: 0.1         # m
    settle_velocity: 0.1         # m/s
    settle_time: 1.0             # s of odometry stamps
    # safety envelope (fly_back): a breach aborts the episode (divergence cost), flies back
    geofence_min: [-30.0, -30.0, -30.0]  # m
    geofence_max: [30.0, 30.0, 30.0]     # m
    min_altitude: -1000.0        # m (z, ENU)
    max_tilt: 1.0                # rad, |roll| and |pitch|
    max_speed: 10.0              # m/s
    max_rate: 10.0               # rad/s, every Euler rate
    # checked on each state and on the state predicted envelope_lookahead s ahead from its own
    # rates (p + v t, tilt + tilt rate t, v + a t, ...): aborts before the limit is crossed
    envelope_lookahead: -1.0     # s; < 0: auto = the largest recent odometry interval + envelope_latency
    envelope_latency: 0.15       # s: the abort reaching the MPC and the vehicle answering it
    # vehicles: [uav1, uav2]     # namespaces (relative) flying a batch at once; unset: this one
