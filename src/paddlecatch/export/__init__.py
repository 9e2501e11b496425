"""Exports that travel: the robot as a self-contained URDF folder
(:mod:`paddlecatch.export.urdf_folder`) and a run as an MCAP file of ROS 2
messages (:mod:`paddlecatch.export.episode_mcap`)."""
