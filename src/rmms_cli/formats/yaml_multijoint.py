"""The catalog form of a module with several joints (``kind: joint`` with a ``joints:`` list), read into SI.

::

    powerball:
      kind: joint
      joints:                              # 1 to 8 joints, from the lower connector outwards
        - joint: revolute                  # or prismatic
          Jo: "Trans(0, 0, 0.1)"           # the module's input frame (lower connector) -> origin of joint 1
          limits: [-170, 170]              # as a one-joint module's: angle unit (length unit for prismatic)
          effort: 176                      # N·m (N); velocity: angle (length) unit per second
          velocity: 72
          mass: 1.2                        # the body before joint 1 (the housing), in the module's input frame
          com: [0, 0, 0.05]
          inertia: [0.004, 0.004, 0.003, 0, 0, 0]
        - joint: revolute
          name: powerball_wrist            # optional; default <module>.<k>: powerball.2
          Jo: "Rot(x, -90)"                # the frame of joint 1 (moved by q1) -> origin of joint 2
          limits: [-110, 110]
          mass: 0.9                        # the body between joint 1 and joint 2, in the frame of joint 1
      Ju: "Trans(0, 0.1, 0) Rot(x, 90)"    # the frame of the last joint (moved by its q) -> upper connector
      distal: {mass: 0.3, com: [0, 0, 0.02]}   # optional: the body after the last joint, in its frame
      interfaces: {in: X, out: X}          # optional, the module's two connectors

Each entry of ``joints`` takes the keys of a one-joint module's joint and body (``joint``,
``Jo``, ``limits``, ``velocity``, ``effort``, ``mass``, ``com``, ``inertia``, and the other
per-joint keys of the catalog) and ``name``; the module takes ``kind``, ``joints``, ``Ju``,
``distal``, ``description`` and ``interfaces``. ``params`` are not accepted on such a module. Either
every joint gives a ``mass`` or none does (``distal`` needs them). The frames are those of
:mod:`rmms_cli.modular.multijoint`. Every mistake raises an error naming the key path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rmms_cli.formats.yaml_interfaces import INTERFACE_KEYS, parse_interfaces
from rmms_cli.formats.yaml_physics import PHYSICS_KEYS, plain_inertial
from rmms_cli.modular.assembly import JointModule
from rmms_cli.modular.multijoint import MAX_MODULE_JOINTS, MultiJointModule, part_name

if TYPE_CHECKING:
    from rmms_cli.formats.yaml_schema import SchemaContext

#: The keys of a module with ``joints`` (the rest belongs to each joint).
MULTI_JOINT_KEYS = {"kind", "joints", "Ju", "distal", "description", *INTERFACE_KEYS}
#: Longest name of a joint, characters.
MAX_JOINT_NAME = 200


def entry_keys(joint_keys: set[str]) -> set[str]:
    """The keys of one entry of ``joints``: a one-joint module's keys (``joint_keys``) but the module's own, and ``name``."""
    return (joint_keys - {"kind", "Ju", "description", "params", *INTERFACE_KEYS}) | {"name"}


def _check_module_keys(ctx: SchemaContext, spec: dict, path: str, per_joint: set[str]) -> None:
    for key in spec:
        if key == "params":
            raise ctx.error(ctx.join(path, key), "a module with 'joints' takes no params")
        if key in per_joint and key != "name":
            raise ctx.error(ctx.join(path, key), f"{key!r} belongs to each entry of 'joints' in a module with several joints")
    ctx.mapping(spec, path, MULTI_JOINT_KEYS, "a module with several joints: kind, joints, Ju, distal, description, interfaces")


def _joint_name(ctx: SchemaContext, module: str, entry: dict, k: int, path: str, seen: set[str]) -> str:
    if entry.get("name") is None:
        name = part_name(module, k)
    else:
        name = ctx.string(entry["name"], ctx.join(path, "name"))
        if len(name) > MAX_JOINT_NAME:
            raise ctx.error(ctx.join(path, "name"), f"a joint name has at most {MAX_JOINT_NAME} characters, got {len(name)}")
    if name in seen:
        raise ctx.error(ctx.join(path, "name"), f"joint name {name!r} is used twice in module {module!r}")
    seen.add(name)
    return name


def parse_multi_joint(ctx: SchemaContext, name: str, spec: dict, path: str, joint_keys: set[str],
                      parse_joint: Callable[[SchemaContext, str, Any, str], Any]) -> MultiJointModule:
    """A catalog module with a ``joints`` list (see the module docstring) -> :class:`~rmms_cli.modular.multijoint.MultiJointModule` (SI).

    Parameters
    ----------
    ctx
        The file, its units and located errors.
    name, spec, path
        The module's name, its mapping and its key path (``modules.powerball``).
    joint_keys
        The keys of a one-joint module (those of an entry of ``joints`` are derived from them).
    parse_joint
        The reader of a one-joint module (``yaml_schema``'s), called on each entry with ``Ju: I``.
    """
    per_joint = entry_keys(joint_keys)
    _check_module_keys(ctx, spec, path, per_joint)
    jpath = ctx.join(path, "joints")
    raw = spec["joints"]
    if not isinstance(raw, list) or not 1 <= len(raw) <= MAX_MODULE_JOINTS:
        raise ctx.error(jpath, f"expected a list of 1 to {MAX_MODULE_JOINTS} joints, got {ctx.describe(raw)}")
    joints: list[JointModule] = []
    seen: set[str] = set()
    for k, entry in enumerate(raw):
        epath = f"{jpath}[{k}]"
        ctx.mapping(entry, epath, per_joint, "one joint: joint, Jo, limits, effort, velocity, mass, com, inertia, name")
        jname = _joint_name(ctx, name, entry, k, epath, seen)
        part = parse_joint(ctx, jname, {**{key: v for key, v in entry.items() if key != "name"}, "kind": "joint", "Ju": "I"}, epath)
        assert isinstance(part, JointModule)  # an entry has a joint, no params
        joints.append(part)
    with_mass = [j.mass is not None for j in joints]
    if any(with_mass) and not all(with_mass):
        k = with_mass.index(False)
        raise ctx.error(f"{jpath}[{k}]", f"give 'mass' for every joint of the module or for none (joints[{with_mass.index(True)}] has one)")
    Ju = ctx.transform(ctx.require(spec, "Ju", path, "the frame of the last joint -> upper connector"), ctx.join(path, "Ju"))
    distal = None
    if spec.get("distal") is not None:
        dpath = ctx.join(path, "distal")
        body = ctx.mapping(spec["distal"], dpath, PHYSICS_KEYS, "the body after the last joint: mass, com, inertia")
        ctx.require(body, "mass", dpath, "the mass of the body after the last joint, kg")
        if not all(with_mass):
            raise ctx.error(dpath, "a distal body needs the bodies of the joints: give 'mass' for every joint too")
        distal = plain_inertial(ctx, body, dpath)
    return MultiJointModule(name=name, joints=tuple(joints), Ju=Ju, distal=distal, interfaces=parse_interfaces(ctx, spec, path))


__all__ = ["MAX_JOINT_NAME", "MULTI_JOINT_KEYS", "entry_keys", "parse_multi_joint"]
