<?xml version="1.0" encoding="UTF-8" ?>
<!--
  SPDX-License-Identifier: Apache-2.0
  Copyright 2026 The quad_mpc_ros Authors

  Fast DDS profile for quad_mpc_ros's nodes (rmw_fastrtps_cpp, ROS 2's default middleware).
  `quad-mpc bringup` and `quad-mpc demo` point their node processes at it unless
  FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE is set; with `ros2 run` or
  `ros2 launch`, export it yourself (README, "Middleware"). The test suite uses the same file.

  Why: discovery runs in each process, so a service client can see a server (service_is_ready)
  before the server has matched the client's response reader (a lost discovery datagram is
  repaired at the next discovery heartbeat, 1 s). rmw_fastrtps's server then blocks for the
  "service" writer's max_blocking_time (default 0.1 s), drops the answer with "failed to send
  response (timeout): client will not receive response", and the call never completes: a
  `reset` or `fala/start` lost right after start-up.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="quad_mpc_ros" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- 30 initial announcements 0.1 s apart (default 5): a process starting next to
               another is found within a few 0.1 s, not at the next periodic announcement -->
          <initialAnnouncements>
            <count>30</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <!-- periodic announcement every 0.5 s (default 3 s) -->
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- every writer: a 0.1 s heartbeat (default 3 s), so a lost sample is repaired promptly -->
  <data_writer profile_name="quad_mpc_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
  <!-- service servers' response writers wait up to 5 s (default 0.1 s) for the client's
       response reader to be matched before they give an answer up -->
  <data_writer profile_name="service">
    <qos>
      <reliability>
        <kind>RELIABLE</kind>
        <max_blocking_time><sec>5</sec><nanosec>0</nanosec></max_blocking_time>
      </reliability>
    </qos>
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
