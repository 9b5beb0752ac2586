"""The rclpy shell the nodes share: QoS, parameters, shutdown, /tf and markers, command line.

The pure cores (:mod:`ssmr_control`'s law, :mod:`ssmr_sim`'s plants) never import this.
"""
