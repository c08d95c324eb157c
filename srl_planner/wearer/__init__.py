"""The wearer in the loop: force tracking under the wearer's motion (``tracking``)."""
