<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for full-resolution clouds on one machine.

  A 576k-point PointCloud2 is 9 MB. Fast DDS's built-in shared-memory
  transport has a 0.5 MB segment per participant, so such a sample goes over
  UDP loopback in 64 kB fragments instead. Measured on a 2-core Xeon (two
  processes, 15 Hz, reliable, depth 1): 50-62 ms median publication -> callback with the
  built-in transports, 20 ms with this profile's 64 MB segment. The segment
  that matters is the *publisher's*; the transports interoperate with
  participants on the default profile (over UDP, at the slower speed).
  UDPv4 stays for discovery and for peers on other machines.

  The perception nodes use this file unless FASTRTPS_DEFAULT_PROFILES_FILE
  is already set or /dev/shm has less than ~70 MB free (the segment plus Fast
  DDS's bookkeeping; they then warn once and keep the default transports),
  see pr2_perception.ros.process.configure_process; give it to
  any other process that publishes clouds, e.g.
    FASTRTPS_DEFAULT_PROFILES_FILE=config/fastdds_large_data.xml tabletop_sim
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large_data</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="pr2_perception_large_data" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large_data</transport_id>
        <transport_id>udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
