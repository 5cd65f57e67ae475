"""Build script: one package for pip (virtualenv, ROS 2 from PyPI) and for colcon (ament_python)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "tlfm_ros"
NODES = ["plant", "reference", "slow_controller", "fast_controller", "mixer", "recorder", "player",
         "example_driver", "viz", "quanser_driver"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/sweeps", glob("config/sweeps/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/layouts", sorted(glob("layouts/*.json") + glob("layouts/*.xml"))),
        (f"share/{PACKAGE}/data/quanser-2dsfl", sorted(glob("data/quanser-2dsfl/*"))),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "scipy", "numba", "pyyaml", "rosbags>=0.11", "matplotlib",
                      "dask[distributed]", "pyarrow",
                      # the live view: the viz node's Foxglove WebSocket server (tlfm up --foxglove)
                      "foxglove-sdk>=0.30,<0.31"],
    extras_require={
        # ROS 2 from PyPI, for machines without a ROS install. Leave it out when a ROS 2 is sourced.
        "ros": [
            "ros-rclpy", "ros-std-msgs", "ros-sensor-msgs", "ros-rosgraph-msgs",
            "ros-std-srvs", "ros-trajectory-msgs", "ros-diagnostic-msgs", "ros-lifecycle-msgs",
            "ros-rcl-interfaces", "ros-rmw-fastrtps-cpp",
            "ros-visualization-msgs", "ros-geometry-msgs",   # the viz node's RViz markers
        ],
        "dev": ["pytest", "mcap", "mcap-ros2-support", "colcon-common-extensions",
                # `make test` runs the tests that start no ROS process two at a time
                "pytest-xdist",
                # test_statespace.py checks the state-space law against python-control's simulation
                "control",
                # test_plugin_acceptance.py builds the example plugin offline (no build isolation)
                "setuptools>=61", "wheel"],
    },
    entry_points={
        "console_scripts": [f"{n} = {PACKAGE}.nodes.{n}:main" for n in NODES]
        + ["tlfm = tlfm_ros.cli:main"],
    },
    zip_safe=False,
)
