"""What the helicopter graph's nodes share (``docs/graph.md``).

- :mod:`heli_nodes.messages`: the contract's messages to and from arrays, sample stamps,
  and the checks that drop malformed messages.
"""
