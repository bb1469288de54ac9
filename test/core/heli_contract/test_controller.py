"""The controller interface (a runtime-checkable protocol) and the registry of types."""

from __future__ import annotations

import subprocess
import sys
from typing import Any, ClassVar

import numpy as np
import pytest

from heli_contract.controller import (
    CONTROLLER_FACTORIES,
    CONTROLLER_TYPES,
    MEASUREMENTS,
    Controller,
    controller_factory,
    make_controller,
)
from heli_contract.validation import FieldError


class _Config:
    def as_dict(self) -> dict[str, Any]:
        return {}

    def as_parameters(self) -> dict[str, Any]:
        return {}


class _Complete:
    measurement: ClassVar[str] = "outputs"
    config = _Config()
    diagnostics = None

    def step(self, measurement: Any, setpoint: Any) -> np.ndarray:
        return np.zeros(2)

    def reset(self) -> None: ...

    def reconfigure(self, **fields: Any) -> None: ...


def test_the_protocol_is_checked_member_by_member() -> None:
    assert isinstance(_Complete(), Controller)
    for member in ("reset", "measurement", "reconfigure"):
        partial = type("Partial", (), {k: v for k, v in vars(_Complete).items()
                                       if k != member and not k.startswith("__")})
        assert not isinstance(partial(), Controller), member
    assert MEASUREMENTS == ("outputs", "state")


def test_the_registry_names_both_controller_types_by_module_path() -> None:
    assert CONTROLLER_TYPES == ("epsac", "lqr")
    for path in CONTROLLER_FACTORIES.values():
        module, _, name = path.partition(":")
        assert module.endswith(".controller") and name == "controller_from_fields"


@pytest.mark.parametrize("name", ["pid", "", None, 3])
def test_an_unknown_type_is_refused_as_the_type_field(name: object) -> None:
    with pytest.raises(FieldError) as info:
        controller_factory(name)  # type: ignore[arg-type]
    assert info.value.field == "type" and info.value.value == name
    assert "known: epsac, lqr" in str(info.value)
    with pytest.raises(FieldError):
        make_controller(name, {})  # type: ignore[arg-type]


def test_importing_the_contract_imports_no_controller_package() -> None:
    code = ("import sys, heli_contract.controller, heli_contract.topics, "
            "heli_contract.diagnostics, heli_contract.paper, heli_contract.validation\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('epsac_controller', 'lqr_controller', 'heli_sim', 'experiments', 'rclpy', "
            "'zenoh', 'node_runtime')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == "[]"
