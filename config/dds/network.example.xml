<?xml version="1.0" encoding="UTF-8"?>
<!-- Several machines: the same topics over UDP, by configuration only. An EXAMPLE, to be
     copied and edited per machine: nothing here is used unless named with --dds-config.

     Replace 10.10.0.1 with this machine's address on the simulator's own network (the one
     interface DDS may use), and list every other drivesim machine as a Peer. Multicast stays
     off: discovery is by unicast to the listed peers only, so nothing is announced on any
     other network. The same file works on every machine once the Interface address is
     changed (a machine's own address in the Peers list is harmless).

     Shared memory is off here; on a machine that runs iox-roudi it may be turned on, and then
     that machine's local peers get their samples through iceoryx while the others get them
     over UDP. docs/dds.md -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="10.10.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="10.10.0.1"/>
        <Peer address="10.10.0.2"/>
      </Peers>
    </Discovery>
    <SharedMemory>
      <Enable>false</Enable>
    </SharedMemory>
  </Domain>
</CycloneDDS>
