"""The bag floor: rosbag2 MCAP bags written and read (CDR, the contract's QoS, reindexing a cut bag,
topic remapping), a bag's identity (the parameters and scenario it was recorded with), and a
tractor's own log (CSV through a column map, NMEA 0183) into a bag and back. Imports ``config``
only (of tractor_sil)."""
