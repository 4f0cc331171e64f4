"""Reading and writing the robot's formats: ROS bags in, ROS 2 bags and live topics out."""
