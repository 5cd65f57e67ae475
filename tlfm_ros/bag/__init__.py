"""rosbag2 bags of the topic contract, written and read with `rosbags` (no rclpy).

The one package that knows the bag format: :mod:`.messages` (the type store and message
factories), :mod:`.writer` (BagWriter, splitting, closing on a signal), :mod:`.parts` (the
storage files of a split bag and its one metadata.yaml), :mod:`.repair` (salvaging a killed
MCAP recording), :mod:`.reader` (opening and streaming), :mod:`.export` (CSV/Parquet) and
:mod:`.from_run` (a run's columns as the bag the lockstep graph records). Topic names,
types and QoS come from :mod:`tlfm_ros.contract`; docs/recording.md describes recordings end
to end.
"""
from tlfm_ros.core import lazy
# the contract's message types, for callers that build messages with this package
from tlfm_ros.contract import (CLOCK_TYPE, DIAGNOSTIC_ARRAY, FLOAT64_ARRAY, JOINT_STATE,
                               JOINT_TRAJECTORY)

# Each name below is loaded from its module on first use (module ``__getattr__``): the recorder,
# which only writes, does not import the reader (rosbags.highlevel), nor `tlfm` the writer.
# (``repair`` is the function once asked for, as the eager imports made it; nothing imports
# the module tlfm_ros.bag.repair by its own name, which would bind the module here first.)
__getattr__ = lazy.from_submodules(__name__, {
    "export_csv": "export", "RUN_BAG": "from_run", "step_messages": "from_run",
    "write_run_bag": "from_run", "BagError": "layout", "is_bag": "layout",
    "TYPESTORE": "messages", "clock": "messages", "float64_array": "messages",
    "joint_state": "messages", "joint_trajectory_point_msg": "messages", "open_bag": "reader",
    "raw_messages": "reader", "read_arrays": "reader", "read_messages": "reader",
    "repair": "repair", "QOS_PRESETS": "writer", "BagWriter": "writer",
    "install_signal_close": "writer", "to_qos": "writer",
})
__all__ = ["BagError", "BagWriter", "CLOCK_TYPE", "DIAGNOSTIC_ARRAY", "FLOAT64_ARRAY",
           "JOINT_STATE", "JOINT_TRAJECTORY", "QOS_PRESETS", "RUN_BAG", "TYPESTORE",
           "clock", "export_csv", "float64_array", "install_signal_close",
           "is_bag", "joint_state", "joint_trajectory_point_msg", "open_bag", "raw_messages",
           "read_arrays", "read_messages", "repair", "step_messages", "to_qos", "write_run_bag"]

