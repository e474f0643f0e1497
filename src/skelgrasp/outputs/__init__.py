"""What a run gives back besides the detection: the JSON records
(:mod:`~skelgrasp.outputs.records`, the one shape the command line and the ROS node write),
where its files go (:mod:`~skelgrasp.outputs.paths`), the live view for Foxglove
(:mod:`~skelgrasp.outputs.liveview`) and the live loop's rate line
(:mod:`~skelgrasp.outputs.rate`). The overlay pictures are :mod:`skelgrasp.viz`."""
