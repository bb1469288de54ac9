"""Scenarios, deterministic runs recorded to rosbag2/MCAP, metrics, figures and the paper
reproduction.
"""
