<?xml version="1.0" encoding="UTF-8" ?>
<!-- Loopback-only Fast DDS participant for every process of the gaze graph.
     UDP on 127.0.0.1 only (no built-in transports, so nothing leaves the machine),
     and fast announcements so discovery takes < 0.1 s.
     No shared-memory transport: with it, a process killed while it subscribes
     (SIGKILL, a crash) stalls delivery to the other subscribers of its topics for
     seconds and loses reliable samples, and a new subscriber may get nothing at all
     (bench/killed_subscriber.py measures it; eProsima/Fast-DDS#5469 reports the same
     on 2.14). A graph that lives through a dead node must not lose messages; UDP on
     loopback costs about 5 % of a trial's wall time on graphs of separate processes
     and nothing on composed ones (their nodes share one participant). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>gaze_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="gaze_localhost_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>gaze_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
            <initialAnnouncements>
              <count>20</count>
              <period>
                <sec>0</sec>
                <nanosec>100000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
