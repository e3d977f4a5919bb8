"""phasmid and ROS 2: the topic mapping and conversions (mapping.py), rmw_zenoh's wire format (rmw_zenoh.py)."""
