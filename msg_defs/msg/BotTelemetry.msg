# One decoded telemetry packet from the bot (CCSDS Space Packet over LTE), as seen on the ground.
std_msgs/Header header           # stamp: ground receive time
uint16 apid                      # CCSDS application process id of the packet
uint16 sequence_count            # CCSDS per-APID sequence count (14 bit)
uint32 packets_lost              # gaps in sequence_count seen so far on this APID
float64 bot_time_s               # s, bot clock at packet generation
BotFlightState flight
sensor_msgs/Imu imu              # bot body frame B; specific force in m/s^2, rate in rad/s
float64 battery_voltage_v        # V
float64 rssi_dbm                 # dBm from AT+CSQ (NaN = unknown)
uint8 registration_status        # +CEREG stat: 1 home, 5 roaming, 2 searching, 3 denied, 0/4 none
