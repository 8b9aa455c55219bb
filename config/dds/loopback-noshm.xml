<?xml version="1.0" encoding="UTF-8"?>
<!-- One machine without shared memory: like loopback.xml (loopback interface only, no
     multicast, discovery by unicast to 127.0.0.1) but every sample goes through UDP on lo, so
     iox-roudi is not needed. For comparison (bench/dds_latency_bench.sh) and for machines
     without iceoryx. docs/dds.md -->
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
      <Enable>false</Enable>
      <LogLevel>warn</LogLevel>
    </SharedMemory>
  </Domain>
</CycloneDDS>
