"""What the helicopter graph's nodes share (``docs/graph.md``).

- :mod:`heli_nodes.messages`: the contract's messages to and from arrays, sample stamps,
  and the checks that drop malformed messages;
- :mod:`heli_nodes.parameters`: a package's parameter table as the runtime's
  declarations;
- :mod:`heli_nodes.qos`: the contract's QoS choices as runtime profiles;
- :mod:`heli_nodes.controller_node`: the one node binding of the controller interface
  (``epsac_node``, ``lqr_node``), and :mod:`heli_nodes.controller_loop`, what it answers
  when (without middleware).
"""
