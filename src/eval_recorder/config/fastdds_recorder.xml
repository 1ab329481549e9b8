<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for eval_recorder_node only (it sets FASTRTPS_DEFAULT_PROFILES_FILE for
     itself unless the environment already names a profile). Deep receive queues let a
     recorder that the OS deschedules for a moment catch up instead of losing samples:
     the default SHM port queue (512 descriptors) is 0.1 s of a 5 kHz topic. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>eval_recorder_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <port_queue_capacity>16384</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>eval_recorder_udp</transport_id>
      <type>UDPv4</type>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="eval_recorder" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>eval_recorder_shm</transport_id>
        <transport_id>eval_recorder_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
