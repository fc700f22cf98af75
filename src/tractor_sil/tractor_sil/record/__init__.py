"""The bag floor: rosbag2 MCAP bags written and read (CDR, the contract's QoS, reindexing a cut bag,
topic remapping) and a bag's identity (the parameters and scenario it was recorded with). Imports
``config`` only."""
