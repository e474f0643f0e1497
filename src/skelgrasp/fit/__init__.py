"""The jaw fit: beyond the paper's four steps, the jaws as they are on each candidate that
step 4's geometry passed (:mod:`~skelgrasp.fit.fingers`), their contacts
(:mod:`~skelgrasp.fit.contacts`), what they meet (:mod:`~skelgrasp.fit.clearance`) and
the grasp's score (:mod:`~skelgrasp.fit.score`)."""
