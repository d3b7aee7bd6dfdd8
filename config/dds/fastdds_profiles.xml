<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profiles of the simulator's processes: every eps_sim node, player and `eps-sim run` child
     points FASTRTPS_DEFAULT_PROFILES_FILE here unless that variable is already set (a user's own file
     wins; copy this profile into it to keep the behaviour). rmw_fastrtps applies each publisher's ROS
     QoS (history, depth, reliability, durability) over this default DataWriter profile.

     heartbeatPeriod (Fast DDS default 3 s): how soon a reliable writer offers a repair to a reader that
     lost samples. A stopped process (SIGSTOP, a debugger, a frozen VM) loses what was queued for it in
     shared memory (its port overflows, or is regenerated once it has not answered for 1 s), and only
     the writer's next heartbeat brings it back: with 3 s a recorder stopped for 3.7 s outlasted the
     10 s step timeout in CI. See src/eps_sim/eps_sim/lockstep/README.md, "A stopped process". -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="eps_sim_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
