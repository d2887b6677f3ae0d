"""Peer implementations run beside ours on the same tasks, their logs converted into our run folders."""

PEERS = ("omnisafe",)  # the peers a suite may declare (``[peers.<name>]``, `benchmark.suite`): one module each
