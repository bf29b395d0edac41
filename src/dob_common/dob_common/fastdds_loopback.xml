<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, ROS 2 Jazzy) participant profile of the workspace: this host only, loopback
  only. Every socket a participant binds is on 127.0.0.1; same-host data also goes through
  shared memory. No multicast locator (discovery by unicast announcements to the ports of
  participant ids 0..31 on 127.0.0.1, as rmw_fastrtps does for LOCALHOST).

  Used with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (see dob_common/dds.py): under
  LOCALHOST, rmw_fastrtps adds a UDPv4 transport of its own without an interface allowlist,
  whose sockets bind 0.0.0.0 and every interface address.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>dob_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>dob_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="dob_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
        <userTransports>
          <transport_id>dob_shm</transport_id>
          <transport_id>dob_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
