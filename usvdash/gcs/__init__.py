"""usvdash as a MAVLink camera for a ground station (QGroundControl's video tracking)."""
