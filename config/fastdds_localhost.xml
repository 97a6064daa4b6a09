<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the crossover_twin nodes when DDS discovery is LOCALHOST (Fast DDS 2.14,
  the ROS 2 Jazzy wheels): config/fastdds.xml (the 100 ms heartbeat, see there) plus transports
  restricted to the loopback interface.

  Chosen by nodes/graph.use_twin_dds_profile when ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
  the environment names no profiles file of its own.

  Why: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone, rmw_fastrtps only sends discovery to
  127.0.0.1; every socket still binds 0.0.0.0 or the machine's interface, so the nodes accept
  traffic from the network. Here the only transports are UDPv4 with the interface allowlist
  127.0.0.1 and shared memory, and discovery has 127.0.0.1 as its initial peer. rmw is then
  given the range SUBNET (use_twin_dds_profile does it), because its LOCALHOST handling adds a
  UDP transport of its own with sockets on 0.0.0.0 and the machine's address; under this profile
  SUBNET discovery runs on the loopback interface only (multicast 239.255.0.1 joined on lo).
  test/ros/test_ros_dds_loopback.py checks the sockets with `ss`.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>crossover_twin_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>crossover_twin_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="crossover_twin_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <avoid_builtin_multicast>true</avoid_builtin_multicast>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports>
        <transport_id>crossover_twin_udp_loopback</transport_id>
        <transport_id>crossover_twin_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <publisher profile_name="crossover_twin_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </publisher>
</profiles>
