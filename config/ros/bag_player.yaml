# ROS 2 parameter file of the bag_player node:
#   ros2 run eps_sim bag_player BAG --ros-args --params-file config/ros/bag_player.yaml
# Every command-line option of `bag_player --help` is also a parameter here (a flag given on the
# command line wins over the file). Modes (who owns /clock):
#   lockstep: false                    free replay, the player publishes /clock from bag time, paced at `rate`
#   lockstep: true                     participant of a live sim_clock: on /clock k publish the bag's step k;
#                                      list the player's last topic in sim_clock's required_topics
#   lockstep: true, own_clock: true    the player is the lockstep clock and waits for `required` topics
bag_player:
  ros__parameters:
    # bag: /bags/step_steer            # the bag directory (or give it as the first argument)
    rate: 1.0                          # free replay: wall pacing factor; 0 (or "max") = as fast as possible
    start_offset: 0.0                  # [s] skip this much of the bag
    duration: 0.0                      # [s] replay at most this much bag time (0 = to the end)
    loop: false                        # free replay: start over at the end
    # topics: ["/driver/handwheel_command", "/driver/speed_command"]   # include list (publish order)
    regex: ""                          # also include topics matching this
    # exclude_topics: ["/diagnostics"]
    exclude_regex: ""
    # remap: ["/vehicle/odom:=/replay/odom"]                          # old:=new
    clock: true                        # free replay: publish /clock
    lockstep: false
    own_clock: false
    # required: ["/eps/motor_command"] # own-clock: one topic per live participant (its last one)
    dt: 0.0                            # [s] lockstep step; 0 = from the bag (custom_data dt_ns), else 1 ms
    delay: 0.0                         # [s] free replay: wait before the first message
    qos_depth: 1000                    # keep-last depth when the bag records none
    timeout: 5.0                       # [s] own-clock: a required topic missing this long -> exit 3
    discovery_timeout: 30.0            # [s] own-clock: wait this long for the required publishers
