"""The first stage: the virtual top-down view of a depth frame (:mod:`.builder`)."""
