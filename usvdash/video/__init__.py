"""Video the way the field carries it: H.264 of the tracker's frames for a ground station.

``frame`` (what the loop publishes, no encoding), ``encoder`` (FFmpeg through PyAV, the optional
``usvdash[video]`` extra, imported only when a stream starts), ``rtp`` (RFC 6184 packets on UDP),
``stream`` (the encoder's own thread, newest frame only) and ``advert`` (what the MAVLink camera
says about the stream). docs/hardware.md, "Video to the ground station".
"""
