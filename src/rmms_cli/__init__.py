"""rmms: kinematics of reconfigurable modular manipulators (Kelmar & Khosla).

The library in a nutshell::

    import rmms_cli
    arm = rmms_cli.load("configs/rmms_6dof.yaml")   # YAML assembly, URDF (base=, tip=) or HRDF
    arm.dh                                          # the generated DH table (SI)
    T = arm.fk(q)                                   # (N,) -> (4, 4), or (B, N) -> (B, 4, 4)
    result = arm.ik(T)                              # IKResult: closed form where there is one, else sr
    every = arm.ik_all(T)                           # every closed-form solution in the limits
    J = arm.jacobian(q)                             # (6, N) in the world frame

The package is laid out in the order of the paper:

``spatial``      SE(3) maths and the ``Trans(...) Rot(...)`` notation
``modular``      modules, assemblies and the modular FK (the ground truth)
``dh``           DH generation (section 3.1) and DH tables
``kinematics``   forward kinematics and the Jacobian from the DH table
``ik``           inverse kinematics (section 4)
``formats``      YAML catalogs and assemblies, URDF, HEBI's HRDF
``experiments``  the paper's experiments
``cli``          the ``rmms`` command line

``__all__`` and ``dir(rmms_cli)`` hold the names above (``load``, ``Arm``, ... imported on first use) and
the subpackages; ``rmms_cli.cli`` (the click commands) is reachable but not part of the library's API.
"""

__version__ = "0.1.0"

import importlib as _importlib

#: Public name -> the module that defines it. Imported on first use (PEP 562), so that
#: ``import rmms_cli`` is cheap: the command line installs its signal handlers before numpy loads.
_EXPORTS = {
    "Arm": "rmms_cli.arm.model",
    "IKOptions": "rmms_cli.ik.options",
    "IKResult": "rmms_cli.ik.options",
    "load": "rmms_cli.arm.model",
    "Assembly": "rmms_cli.modular.assembly",
    "DHTable": "rmms_cli.dh.table",
    "JointModule": "rmms_cli.modular.assembly",
    "LinkModule": "rmms_cli.modular.assembly",
    "ModularChain": "rmms_cli.modular.assembly",
    "ParametricModule": "rmms_cli.modular.assembly",
    "RmmsInputError": "rmms_cli.errors",
    "Stage": "rmms_cli.modular.assembly",
    "dh_frames": "rmms_cli.kinematics.fk",
    "fk": "rmms_cli.kinematics.fk",
    "generate_dh": "rmms_cli.dh.generation",
    "load_assembly": "rmms_cli.formats.load",
    "load_catalog": "rmms_cli.formats.yaml_schema",
    "modular_fk": "rmms_cli.modular.assembly",
    "to_modified": "rmms_cli.dh.table",
}
#: The library's subpackages, imported on first use (the layers of the docstring's table).
_SUBPACKAGES = (
    "spatial", "modular", "dh", "kinematics", "dynamics", "collision", "ik", "formats", "arm", "batch", "plotting",
    "experiments", "design", "process",
)  # fmt: skip
#: Reachable as ``rmms_cli.cli`` but not the library's API (click commands; ``rmms --help`` documents them).
_NOT_API = ("cli",)

__all__ = sorted(_EXPORTS) + sorted(_SUBPACKAGES)


def __getattr__(name: str):  # noqa: ANN202 - any value; typing is not imported here (import rmms_cli stays cheap)
    # a name of _EXPORTS or a subpackage, imported on first access (no docstring: griffe would render it)
    if name in _EXPORTS:
        value = getattr(_importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES or name in _NOT_API:
        return _importlib.import_module(f"rmms_cli.{name}")
    raise AttributeError(f"module 'rmms_cli' has no attribute {name!r}")


def __dir__() -> list[str]:
    # __all__ (and __version__): dir() shows the API and nothing else
    return sorted([*__all__, "__version__"])
