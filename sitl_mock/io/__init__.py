"""The mock's I/O: the MAVLink frame codec and UDP links, the lockstep clock's clients, the
truth log, each vehicle's node wiring PX4 behaviour to its links, and the main loop."""
