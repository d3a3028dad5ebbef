"""
Files in and out.

Parameter files, the topic contract, the JointState CDR codec, MCAP and CSV recordings, and
where the package's configuration is installed.

Imports the core and the simulation's configuration (to load simulator parameter files).
"""
