"""ament_python build description of sea_diagnostics."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "sea_diagnostics"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/sros2", glob("config/sros2/*.xml")),
    ],
    # numpy, scipy, PyYAML and matplotlib come from rosdep (package.xml) on a ROS install
    # and from requirements.txt in the virtual environment; rclpy is never a pip dependency.
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="sea_diagnostics maintainers",
    maintainer_email="maintainers@sea-diagnostics.invalid",
    description="Model-based sensor diagnostics for series elastic actuator joints",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "sea-diagnostics = sea_diagnostics.app.cli:main",
            "monitor = sea_diagnostics.nodes.monitor_node:main",
            "simulator = sea_diagnostics.nodes.simulator_node:main",
        ],
    },
)
