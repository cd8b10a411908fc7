<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for ros_cw_safety (FASTRTPS_DEFAULT_PROFILES_FILE).
  A VLP-16 revolution is 0.6-1.3 MB; the default 512 KiB shared-memory segment drops
  (best effort) or delays (reliable) such messages between processes. An 8 MiB segment carries
  them intact; UDPv4 stays enabled for other hosts and for discovery.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cw_shm</transport_id>
      <type>SHM</type>
      <segment_size>8388608</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>cw_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cw_safety_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cw_shm</transport_id>
        <transport_id>cw_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
