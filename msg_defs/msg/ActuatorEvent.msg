# An actuator event that changes the simulated world (sim backends -> sim_world).
uint8 EVENT_SET_ELEVATION=0      # value[0] = elevation rad
uint8 EVENT_SET_PRELOAD=1        # value[0] = spring compression m
uint8 EVENT_SET_WHEELS=2         # value[0..1] = wheel speeds rad/s
uint8 EVENT_LOAD_ATTITUDE=3      # value[0..3] = bot attitude quaternion x, y, z, w (launch frame)
uint8 EVENT_RELEASE=4            # latch opened: the stroke starts (separation follows it, ~25 ms)
uint8 EVENT_IGNITE=5             # igniter line fired
uint8 EVENT_RESET=6              # new bot in the launcher (elevation, preload and wheels stay as set)
# header.stamp: EVENT_RELEASE and EVENT_IGNITE take effect at exactly this sim time (required: zero,
# behind the world's state, stale or far-future stamps are refused and counted, sim_world_node.py);
# the other events take effect when they arrive, whatever their stamp.
std_msgs/Header header
uint8 event                      # EVENT_* above
float64[] value                  # per EVENT_* above (SI: rad, m, rad/s)
