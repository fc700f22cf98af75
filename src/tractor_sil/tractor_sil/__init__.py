"""Bringup of the tractor SIL: the ROS-free runner, bag tools, metrics, plots and the CLI."""
