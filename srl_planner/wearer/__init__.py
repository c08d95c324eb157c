"""The wearer in the loop: body load (:mod:`.load`), force tracking (:mod:`.tracking`).

The tracking's PI gains start from the bench's (:mod:`.bench_gains`), kept on disk (:mod:`.gain_cache`).
"""
