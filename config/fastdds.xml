<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS timing of the reliable protocol for the cml_maze_ros nodes (the default writer
  and reader profiles; the ROS QoS of each topic, from msg_defs/topics.yaml, still sets
  reliability, durability and history). Every node points Fast DDS at this file
  (FASTDDS_DEFAULT_PROFILES_FILE) unless that variable is set already or
  CML_DDS_PROFILE=none (cml_maze_ros/ros/dds_profile.py).

  A reliable reader learns that it missed a sample from the writer's next heartbeat (or
  the next sample); Fast DDS's default heartbeat period is 3 s, so one packet lost on a
  link held up grid_target, object_query or subgoal (and everything after it on that
  topic) for up to 3 s. Here a writer with unacknowledged samples sends a heartbeat every
  10 ms, and writer and reader answer NACKs and heartbeats at once instead of after 5 ms.
  A writer whose samples are all acknowledged sends no periodic heartbeat, so an idle
  graph costs nothing more. docs/hosts.md gives the measurements.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="cml_maze_writer" is_default_profile="true">
      <times>
        <initial_heartbeat_delay><sec>0</sec><nanosec>2000000</nanosec></initial_heartbeat_delay>
        <heartbeat_period><sec>0</sec><nanosec>10000000</nanosec></heartbeat_period>
        <nack_response_delay><sec>0</sec><nanosec>0</nanosec></nack_response_delay>
      </times>
    </data_writer>
    <data_reader profile_name="cml_maze_reader" is_default_profile="true">
      <times>
        <heartbeat_response_delay><sec>0</sec><nanosec>0</nanosec></heartbeat_response_delay>
      </times>
    </data_reader>
  </profiles>
</dds>
