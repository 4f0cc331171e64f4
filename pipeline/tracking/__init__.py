"""Tracking half of the pipeline: UKF per person with wrap-around, GNN association, the target and
its re-identification, and the robot's ego-motion (ground frame)."""
