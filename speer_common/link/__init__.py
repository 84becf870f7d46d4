"""The SPEER ground link, shared by both ends (the bot's endpoint and `ground_link_node`).

One UDP datagram carries one CCSDS Space Packet (`spacepackets`), 14-bit sequence count per APID,
and a CRC-16/CCITT-FALSE packet error control field after the data (as PUS packets carry), so a
damaged datagram is told apart from a forged one:

- `packets`: APIDs, framing, telemetry payloads (state, IMU, gyro-rate stream, link status,
  retransmission requests) and their typed errors.
- `auth`: the shared key file and HMAC-SHA256 signing with a monotonic counter.
- `commands`: plan upload, arm, disarm, ignition trim, and the bot's signed acknowledgement.
- `files`: files (camera JPEGs, the flight log) over CFDP class 2 (`cfdppy`) in immediate NAK mode,
  with an inactivity timeout of our own on both ends.
"""
