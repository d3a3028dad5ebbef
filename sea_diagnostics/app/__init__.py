"""
The application.

The ``sea-diagnostics`` command line, tables and figures, and the generated parameter
reference.

May import every layer; the ROS nodes only inside the ``demo`` command, which runs them.
"""
