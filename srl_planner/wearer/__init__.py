"""The wearer in the loop: the load the arm puts on the body (:mod:`.load`)."""
