"""The plant: rigid body, rotors, aerodynamics, wind, disturbances, contacts and the
sensors' error models. Pure computation: no MAVLink, no sockets."""
