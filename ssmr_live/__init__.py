"""Live view of a run over the Foxglove WebSocket protocol (foxglove-sdk): no ROS."""
