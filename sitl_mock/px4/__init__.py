"""PX4's behaviour without I/O: commander (arming, modes, failsafes), navigator, land
detector, offboard input, parameter, mission and FTP servers, and the MAVLink streams a
vehicle sends. Messages in, messages out; no sockets."""
