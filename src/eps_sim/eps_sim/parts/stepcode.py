"""A part's ``step(k)`` is made from its ``step_code``, so the two cannot differ.

Each part class writes its step once, as source (``step_code(name) -> (bindings, statements)``,
see :mod:`eps_sim.parts`): the batch engine inlines that source into its generated step loop,
and :func:`step_from_code` compiles the same source into the part's ``step`` method, which the
ROS nodes call. For the controller part, e.g., ``step`` is::

    def step(self, k):
        self_law_step = self._controller_step
        self_law = self.controller
        self.motor_command = self_law_step(self.torsion_bar_torque, self.vehicle_speed, ...)
        self.assist_torque = self_law.assist_torque_column
        ...
"""
from __future__ import annotations

from typing import TypeVar

T = TypeVar("T", bound=type)


def step_source(cls: type) -> str:
    """The source of ``cls.step(self, k)``, from ``cls.step_code("self")``."""
    bindings, statements = cls.step_code("self")
    lines = [f"{local} = {expression}" for local, expression in bindings.items()] + list(statements)
    return "def step(self, k):\n" + "".join(f"    {line}\n" for line in lines or ["pass"])


def step_from_code(cls: T) -> T:
    """Class decorator: define ``cls.step(self, k)`` by compiling :func:`step_source`."""
    namespace: dict[str, object] = {}
    exec(compile(step_source(cls), f"<{cls.__module__}.{cls.__name__}.step>", "exec"), namespace)  # noqa: S102
    step = namespace["step"]
    step.__qualname__ = f"{cls.__name__}.step"  # type: ignore[attr-defined]
    step.__module__ = cls.__module__
    step.__doc__ = (f"Step k: compute the outputs from the input slots (inputs of step k-1).\n\n"
                    f"Compiled from :meth:`{cls.__name__}.step_code`::\n\n    "
                    + step_source(cls).replace("\n", "\n    "))
    cls.step = step  # type: ignore[attr-defined]
    return cls
