"""`uwbswarm host`: the daemon on each drone's Raspberry Pi (and the ground station's computer).

board_link (the UWB board: serial or CAN), timebase (board and swarm time on the daemon's clock),
range_table (one distance matrix with ages), control (localization, guidance, watchdog),
flight_controller (MAVLink 2 to ArduPilot or PX4), daemon (the step that ties them together),
config and board_uri (what the user writes), runner and status (the realtime loop and what it
shows).
"""
