"""The robot formats on the server: live outputs (Foxglove, rosbridge) and their REST routes."""
