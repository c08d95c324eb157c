"""The wearer in the loop: body load (:mod:`.load`) and force tracking (:mod:`.tracking`)."""
