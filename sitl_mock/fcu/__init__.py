"""PX4's multicopter flight controller: position loop, attitude and rate loops, mixer, and
the setpoint record the commander hands it. Pure computation: no MAVLink, no sockets."""
