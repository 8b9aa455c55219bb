<?xml version="1.0" encoding="UTF-8"?>
<!-- drivesim's default DDS configuration: one machine. Binds to the loopback interface only,
     no multicast (discovery by unicast to 127.0.0.1), and hands samples between local
     processes through iceoryx shared memory (iox-roudi must run first, with
     config/iceoryx/roudi.toml). Every drivesim DDS program uses this file unless given
     another with --dds-config; none ever runs on Cyclone's built-in default. docs/dds.md -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <!-- Without multicast, each participant takes a port index so that its peers can find it
           by unicast; 20 participants per domain on this machine. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <SharedMemory>
      <Enable>true</Enable>
      <LogLevel>warn</LogLevel>
    </SharedMemory>
  </Domain>
</CycloneDDS>
