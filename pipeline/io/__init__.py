"""What goes in and out of the pipeline: frame sources (videos, folders, cameras, ROS bags), files and
their contracts (tracks JSONL, annotations), and the robot's formats out (ROS 2 bags, live topics)."""
