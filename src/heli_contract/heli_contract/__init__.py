"""What every package of the workspace shares, with no middleware and no model code.

- :mod:`heli_contract.paper`: the paper's printed constants, the single source of them;
- :mod:`heli_contract.validation`: the shared value checks and :class:`FieldError`;
- :mod:`heli_contract.topics`: the graph contract: topic names, message types, units of
  each field, QoS of each topic, joint names;
- :mod:`heli_contract.diagnostics`: a controller's diagnostics as ``DiagnosticStatus``
  field values, and back;
- :mod:`heli_contract.controller`: the controller interface (:class:`Controller`) and
  the registry of controller types;
- :mod:`heli_contract.bounded_yaml`: the one bounded YAML loader every reader of YAML
  files uses (size, depth, alias expansion and node count limits).

Importing this package imports nothing; its modules import the standard library and
numpy (``paper`` and ``topics`` the standard library only; ``bounded_yaml`` PyYAML),
never a middleware or another package of the workspace.
"""
